#pragma once
// GCC 12 flags its own AVX-512 intrinsics (the _mm512_undefined_* self-initializations, GCC bug
// 105593) wherever Eigen's AVX-512 packet code is inlined — its sin / cos, its 8×8 transposes of
// doubles (ptranspose, in products at -O1): a false "used uninitialized" in avx512fintrin.h. The
// diagnostic state that applies is the one in force where that header is first included, so it
// is silenced for that include only. Include this before Eigen (the precompiled headers start
// with it, cmake/precompiled_headers.cmake); elsewhere it does nothing.
#if defined(__GNUC__) && !defined(__clang__) && (defined(__x86_64__) || defined(__i386__))
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#endif
