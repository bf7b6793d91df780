// Per-pixel loops built twice, for plain x86-64 and for AVX2, the loader picking one by the
// CPU (GCC's and Clang's target_clones; elsewhere one plain build).
#pragma once

// Plain x86-64 stops at SSE2, whose vectoriser cannot split interleaved colour channels and
// works 16 bytes at a time. AVX2 does not bring FMA: float arithmetic rounds as in the
// plain build, so both give the same bytes.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && defined(__ELF__)
#define TCMPC_PIXEL_LOOP __attribute__((target_clones("avx2", "default")))
#else
#define TCMPC_PIXEL_LOOP
#endif
