// Included last by every CPU twin's source (host/cl/sh_kernel.cpp, transfer_twins.cpp,
// transfer_rotation.cpp): the twins must round like the kernels, which disable contraction
// (FP_CONTRACT OFF in kernels/*.cl), so no fused multiply-add here either, whatever -march a
// build uses (GCC's C++ default is -ffp-contract=fast, clang's "on"; baseline x86-64 has no FMA,
// a -march=native build would). Applies to the functions defined after the include.
#pragma once

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
