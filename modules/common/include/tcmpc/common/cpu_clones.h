// Functions built more than once, for plain x86-64 and for newer vector units, the loader
// picking one by the CPU (target_clones: an ELF ifunc; elsewhere one plain build).
#pragma once

// TCMPC_AVX2_CLONES: plain x86-64 and AVX2. Plain x86-64 stops at SSE2 (16 bytes, two
// doubles, an instruction; its vectoriser cannot split interleaved colour channels). AVX2
// does not bring fused multiply-add, so arithmetic rounds as in the plain build and both
// clones give the same bytes.
// TCMPC_FMA_CLONES: those two and x86-64-v3 (AVX2 with fused multiply-add, GCC's spelling):
// a x + b y rounds once instead of twice there, so results may differ in the last bits
// from the other clones'.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && defined(__ELF__)
#define TCMPC_AVX2_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define TCMPC_AVX2_CLONES
#endif
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__ELF__)
#define TCMPC_FMA_CLONES __attribute__((target_clones("arch=x86-64-v3", "avx2", "default")))
#else
#define TCMPC_FMA_CLONES
#endif
