/*
 * TD_KERNEL_CLONES: a hot loop of the time step compiled twice, for the
 * baseline x86-64 (SSE2, two doubles per instruction) and for AVX2 (four),
 * the copy chosen once at load time by the processor's features (GCC's
 * target_clones through a glibc ifunc).  The binary still runs on any
 * x86-64.  The results are the same bits on both copies: the build is ISO C
 * (-std=c11), so GCC contracts no multiply-add into an FMA, and without
 * -ffast-math it reorders no floating-point sum; AVX2 only does the same
 * operations four at a time.  No AVX-512 copy: valgrind (3.19) cannot run
 * it.  Private to the library.
 */
#ifndef TD_CORE_KERNEL_H
#define TD_CORE_KERNEL_H

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(TD_NO_KERNEL_CLONES)
#define TD_KERNEL_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define TD_KERNEL_CLONES
#endif

#endif
