// The dipole gather of the subsurface bake: for each vertex p, the sum over the surface points j
// of R_d(|p - x_j|) A_j t_j (host/core/dipole.h), walked over a tree of the points whose far
// nodes stand in for their points.
//
// Contract and layouts: host/cl/dipole_kernel.h. CPU twin: host/cl/dipole_kernel.cpp
// (dipole_gather_twin), the same float operations in the same order; FP_CONTRACT is off, the
// only operations beyond + - * are sqrt and division (correctly rounded when the host passes
// -cl-fp32-correctly-rounded-divide-sqrt) and PRT_EXP (prt_shared.h: rint, ldexp and
// arithmetic), so on a conforming device the two agree bit for bit.
#include "prt_shared.h"

#pragma OPENCL FP_CONTRACT OFF

// o[c][i] += w_c v[c or 0][i] for the three channels, w_c = SCALE x the profile at D2.
void dipole_add(__global float* o, float d2, float scale, __global const float* v, int coeffs,
                int in_channels, __constant float* ch) {
  for (int c = 0; c < 3; ++c) {
    float w;
    PRT_DIPOLE_PROFILE(d2, ch[PRT_DIPOLE_CHANNEL_FLOATS * c], ch[PRT_DIPOLE_CHANNEL_FLOATS * c + 1],
                       ch[PRT_DIPOLE_CHANNEL_FLOATS * c + 2],
                       ch[PRT_DIPOLE_CHANNEL_FLOATS * c + 3], w, sqrt, rint, ldexp);
    w = w * scale;
    __global const float* vc = v + (in_channels == 1 ? 0 : c) * coeffs;
    __global float* oc = o + c * coeffs;
    for (int i = 0; i < coeffs; ++i) oc[i] = oc[i] + w * vc[i];
  }
}

__kernel void dipole_gather(int first, int count, int nodes, int coeffs, int in_channels,
                            __global const float4* points, __global const float* irradiance,
                            __global const float* self_weight, __global const float4* node_geom,
                            __global const int2* node_link, __global const float* aggregates,
                            __constant float* ch, float theta2, float size_limit, float cutoff,
                            __global float* out) {
  const int g = get_global_id(0);
  if (g >= count) return;
  const int p = first + g;
  const int width = in_channels * coeffs;
  __global float* o = out + (size_t)g * 3 * coeffs;
  __global const float* tp = irradiance + (size_t)p * width;
  for (int c = 0; c < 3; ++c) {
    const float w = self_weight[3 * p + c];
    __global const float* vc = tp + (in_channels == 1 ? 0 : c) * coeffs;
    for (int i = 0; i < coeffs; ++i) o[c * coeffs + i] = w * vc[i];
  }
  const float4 q = points[p];
  const float cutoff2 = cutoff * cutoff;
  int n = 0;
  while (n < nodes) {
    const float4 geo = node_geom[n];
    const int2 link = node_link[n];
    const float dx = geo.x - q.x, dy = geo.y - q.y, dz = geo.z - q.z;
    const float d2 = dx * dx + dy * dy + dz * dz;
    if (link.y >= 0) {
      if (link.y != p && d2 <= cutoff2)
        dipole_add(o, d2, points[link.y].w, irradiance + (size_t)link.y * width, coeffs,
                   in_channels, ch);
      n = n + 1;
      continue;
    }
    const float rad = geo.w;
    if (rad * rad < theta2 * d2 && rad < size_limit) {
      dipole_add(o, d2, 1.0f, aggregates + (size_t)(-1 - link.y) * width, coeffs, in_channels,
                 ch);
      n = link.x;
      continue;
    }
    const float reach = cutoff + rad;
    n = d2 > reach * reach ? link.x : n + 1;
  }
}
