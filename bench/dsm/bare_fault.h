/* The bare C programs the DSM benchmarks are measured against: the same kernel
 * mechanisms with nothing else — no classes, no state machine, no statistics — so the cost our
 * code adds on top is visible. Each function runs one measurement in the calling process and
 * writes every sample (microseconds, measured on the faulting or acquiring thread) to `out`.
 * CPU arguments < 0 mean "not pinned". Return 0, or -1 with a reason in `err` (256 bytes).
 * Not thread-safe with each other (each uses its own threads internally). */
#ifndef VMDSM_BARE_FAULT_H
#define VMDSM_BARE_FAULT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Sources are as large as the region (each unit comes from its own memory, as from an owner),
 * never one hot buffer, so the bare programs move the same bytes ours do.
 *
 * A fault on an anonymous missing-mode range, resolved by a handler thread with UFFDIO_COPY
 * (minor = 0) or, memfd-backed, by filling through an alias mapping and UFFDIO_CONTINUE
 * (minor = 1). One sample per unit of `unit` bytes (the fault touches its first byte). */
int bare_local_fault(size_t unit, int iters, int minor, int fault_cpu, int handler_cpu,
                     double* out, char* err);

/* The same fault, but the handler fetches the unit over TCP loopback from a server thread
 * (16-byte request, `unit`-byte reply received into a buffer) and resolves it with UFFDIO_COPY. */
int bare_remote_fault(size_t unit, int iters, int fault_cpu, int handler_cpu, int server_cpu,
                      double* out, char* err);

/* A request/reply of `bytes` over TCP loopback without any fault: the object DSM's miss floor. */
int bare_remote_fetch(size_t bytes, int iters, int client_cpu, int server_cpu, double* out,
                      char* err);

/* A direct-mapped software cache (tag + pin count per slot, one CAS to acquire, one atomic
 * decrement to release), all hits: nanoseconds per acquire+release, averaged over `iters`. */
double bare_cache_hit_ns(uint64_t iters, uint32_t slots);

/* Plain loads: nanoseconds per random one-byte load from `bytes` of ordinary memory. */
double bare_plain_load_ns(const uint8_t* data, uint64_t bytes, uint64_t iters);

#ifdef __cplusplus
}
#endif

#endif
