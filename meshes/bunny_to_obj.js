// Writes the npm `bunny` package's mesh (positions, cells) as a Wavefront OBJ file.
// Usage: node bunny_to_obj.js PACKAGE_DIR OUT.obj
'use strict';
const fs = require('fs');
const [pkgDir, out] = process.argv.slice(2);
if (!pkgDir || !out) {
  console.error('usage: node bunny_to_obj.js PACKAGE_DIR OUT.obj');
  process.exit(2);
}
const bunny = require(require('path').resolve(pkgDir));
const lines = ['# Stanford bunny (Stanford 3D Scanning Repository) from the npm package "bunny"'];
for (const p of bunny.positions) lines.push(`v ${p[0]} ${p[1]} ${p[2]}`);
for (const c of bunny.cells) lines.push(`f ${c[0] + 1} ${c[1] + 1} ${c[2] + 1}`);  // OBJ is 1-based
fs.writeFileSync(out, lines.join('\n') + '\n');
