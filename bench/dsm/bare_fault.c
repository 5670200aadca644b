/* See bare_fault.h. Plain C on purpose: these are the baselines. */
#define _GNU_SOURCE
#include "bench/dsm/bare_fault.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/userfaultfd.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>
#include <arpa/inet.h>

#define PAGE 4096

static double now_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e6 + (double)t.tv_nsec / 1e3;
}

static void pin(int cpu) {
    if (cpu < 0) return;
    cpu_set_t s;
    CPU_ZERO(&s);
    CPU_SET(cpu, &s);
    pthread_setaffinity_np(pthread_self(), sizeof s, &s);
}

static int open_uffd(uint64_t features, char* err) {
    int fd = -1;
    int dev = open("/dev/userfaultfd", O_RDWR | O_CLOEXEC);
    if (dev >= 0) {
        fd = ioctl(dev, USERFAULTFD_IOC_NEW, O_CLOEXEC | O_NONBLOCK);
        close(dev);
    }
    if (fd < 0) fd = (int)syscall(SYS_userfaultfd, O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) {
        snprintf(err, 256, "userfaultfd: %s", strerror(errno));
        return -1;
    }
    struct uffdio_api api = {.api = UFFD_API, .features = features};
    if (ioctl(fd, UFFDIO_API, &api) != 0) {
        snprintf(err, 256, "UFFDIO_API: %s", strerror(errno));
        close(fd);
        return -1;
    }
    return fd;
}

static int connect_loopback(int port) {
    int s = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(s, (struct sockaddr*)&a, sizeof a) != 0) {
        close(s);
        return -1;
    }
    int one = 1;
    setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    return s;
}

static int recv_all(int s, void* p, size_t n) {
    size_t got = 0;
    while (got < n) {
        ssize_t r = recv(s, (char*)p + got, n - got, 0);
        if (r <= 0) {
            if (r < 0 && errno == EINTR) continue;
            return -1;
        }
        got += (size_t)r;
    }
    return 0;
}

/* ---- server: answers {offset, len} with len bytes of a static buffer ---- */
struct server {
    int listen_fd, port, cpu;
    size_t max;   /* largest reply */
    size_t total; /* bytes served from (requests carry offsets into them, as an owner's memory) */
    pthread_t thread;
};

static void* server_main(void* arg) {
    struct server* sv = arg;
    pin(sv->cpu);
    int c = accept4(sv->listen_fd, NULL, NULL, SOCK_CLOEXEC);
    if (c < 0) return NULL;
    int one = 1;
    setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    char* data = malloc(sv->total);
    memset(data, 0x5a, sv->total);
    uint64_t req[2];
    while (recv_all(c, req, sizeof req) == 0) {
        size_t n = (size_t)req[1];
        if (n > sv->max || req[0] + n > sv->total) break;
        const char* from = data + req[0];
        size_t sent = 0;
        while (sent < n) {
            ssize_t w = send(c, from + sent, n - sent, MSG_NOSIGNAL);
            if (w <= 0) break;
            sent += (size_t)w;
        }
    }
    free(data);
    close(c);
    return NULL;
}

static int server_start(struct server* sv, size_t max, size_t total, int cpu, char* err) {
    sv->max = max;
    sv->total = total;
    sv->cpu = cpu;
    sv->listen_fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = 0};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (bind(sv->listen_fd, (struct sockaddr*)&a, sizeof a) != 0 || listen(sv->listen_fd, 4) != 0 ||
        getsockname(sv->listen_fd, (struct sockaddr*)&a, &len) != 0) {
        snprintf(err, 256, "loopback listen: %s", strerror(errno));
        return -1;
    }
    sv->port = ntohs(a.sin_port);
    pthread_create(&sv->thread, NULL, server_main, sv);
    return 0;
}

static void server_stop(struct server* sv) {
    pthread_join(sv->thread, NULL);
    close(sv->listen_fd);
}

/* ---- fault handler thread ---- */
struct handler {
    int uffd, stop_fd, cpu, minor, sock;
    size_t unit;
    char* base;
    char* alias; /* minor mode */
    char* src;   /* the units' bytes: a buffer as large as the region (local) or one unit (remote) */
    pthread_t thread;
};

static void* handler_main(void* arg) {
    struct handler* h = arg;
    pin(h->cpu);
    struct pollfd fds[2] = {{h->uffd, POLLIN, 0}, {h->stop_fd, POLLIN, 0}};
    struct uffd_msg msg[16];
    for (;;) {
        ssize_t n = read(h->uffd, msg, sizeof msg);
        if (n <= 0) {
            if (poll(fds, 2, -1) < 0 && errno != EINTR) break;
            if (fds[1].revents) break;
            continue;
        }
        for (size_t i = 0; i < (size_t)n / sizeof msg[0]; ++i) {
            if (msg[i].event != UFFD_EVENT_PAGEFAULT) continue;
            uint64_t off = (msg[i].arg.pagefault.address - (uint64_t)(uintptr_t)h->base) / h->unit * h->unit;
            const char* from = h->src + off;
            if (h->sock >= 0) {
                uint64_t req[2] = {off, h->unit};
                if (send(h->sock, req, sizeof req, MSG_NOSIGNAL) != (ssize_t)sizeof req ||
                    recv_all(h->sock, h->src, h->unit) != 0)
                    return NULL;
                from = h->src;
            }
            if (h->minor) {
                memcpy(h->alias + off, from, h->unit);
                struct uffdio_continue c = {.range = {(uint64_t)(uintptr_t)(h->base + off), h->unit}};
                while (ioctl(h->uffd, UFFDIO_CONTINUE, &c) != 0 && errno == EAGAIN) {
                }
            } else {
                struct uffdio_copy c = {.dst = (uint64_t)(uintptr_t)(h->base + off),
                                        .src = (uint64_t)(uintptr_t)from,
                                        .len = h->unit};
                while (ioctl(h->uffd, UFFDIO_COPY, &c) != 0 && errno == EAGAIN) {
                }
            }
        }
    }
    return NULL;
}

static int run_faults(size_t unit, int iters, int minor, int fault_cpu, int handler_cpu,
                      int sock, double* out, char* err) {
    const size_t bytes = unit * (size_t)iters;
    int memfd = -1;
    char *base, *alias = NULL;
    if (minor) {
        memfd = memfd_create("bare", MFD_CLOEXEC);
        if (memfd < 0 || ftruncate(memfd, (off_t)bytes) != 0) {
            snprintf(err, 256, "memfd: %s", strerror(errno));
            return -1;
        }
        base = mmap(NULL, bytes, PROT_READ, MAP_SHARED, memfd, 0);
        alias = mmap(NULL, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, memfd, 0);
    } else {
        base = mmap(NULL, bytes, PROT_READ, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    }
    if (base == MAP_FAILED || alias == MAP_FAILED) {
        snprintf(err, 256, "mmap: %s", strerror(errno));
        return -1;
    }
    madvise(base, bytes, MADV_NOHUGEPAGE);
    if (alias) madvise(alias, bytes, MADV_NOHUGEPAGE);
    int uffd = open_uffd(minor ? (UFFD_FEATURE_MISSING_SHMEM | UFFD_FEATURE_MINOR_SHMEM) : 0, err);
    if (uffd < 0) return -1;
    struct uffdio_register r = {.range = {(uint64_t)(uintptr_t)base, bytes},
                                .mode = minor ? (UFFDIO_REGISTER_MODE_MISSING | UFFDIO_REGISTER_MODE_MINOR)
                                              : UFFDIO_REGISTER_MODE_MISSING};
    if (ioctl(uffd, UFFDIO_REGISTER, &r) != 0) {
        snprintf(err, 256, "UFFDIO_REGISTER: %s", strerror(errno));
        close(uffd);
        return -1;
    }
    int pipefd[2];
    if (pipe2(pipefd, O_CLOEXEC) != 0) return -1;
    struct handler h = {.uffd = uffd, .stop_fd = pipefd[0], .cpu = handler_cpu, .minor = minor,
                        .sock = sock, .unit = unit, .base = base, .alias = alias};
    /* Local fills copy from a prefilled buffer as large as the region (like the pages of an owner
     * or a file cache: not one hot unit); remote fills receive into one unit. */
    const size_t src_bytes = sock >= 0 ? unit : bytes;
    h.src = aligned_alloc(PAGE, src_bytes);
    memset(h.src, 0x5a, src_bytes);
    pthread_create(&h.thread, NULL, handler_main, &h);
    cpu_set_t old;
    pthread_getaffinity_np(pthread_self(), sizeof old, &old);
    pin(fault_cpu);
    volatile char sink = 0;
    for (int i = 0; i < iters; ++i) {
        const double t0 = now_us();
        sink += *(volatile char*)(base + (size_t)i * unit);
        out[i] = now_us() - t0;
    }
    (void)sink;
    pthread_setaffinity_np(pthread_self(), sizeof old, &old);
    char c = 1;
    if (write(pipefd[1], &c, 1) != 1) {
    }
    pthread_join(h.thread, NULL);
    close(pipefd[0]);
    close(pipefd[1]);
    close(uffd);
    free(h.src);
    munmap(base, bytes);
    if (alias) munmap(alias, bytes);
    if (memfd >= 0) close(memfd);
    return 0;
}

int bare_local_fault(size_t unit, int iters, int minor, int fault_cpu, int handler_cpu,
                     double* out, char* err) {
    return run_faults(unit, iters, minor, fault_cpu, handler_cpu, -1, out, err);
}

int bare_remote_fault(size_t unit, int iters, int fault_cpu, int handler_cpu, int server_cpu,
                      double* out, char* err) {
    struct server sv;
    if (server_start(&sv, unit, unit * (size_t)iters, server_cpu, err) != 0) return -1;
    int s = connect_loopback(sv.port);
    if (s < 0) {
        snprintf(err, 256, "connect: %s", strerror(errno));
        return -1;
    }
    int rc = run_faults(unit, iters, 0, fault_cpu, handler_cpu, s, out, err);
    close(s);
    server_stop(&sv);
    return rc;
}

int bare_remote_fetch(size_t bytes, int iters, int client_cpu, int server_cpu, double* out,
                      char* err) {
    struct server sv;
    if (server_start(&sv, bytes, bytes * (size_t)iters, server_cpu, err) != 0) return -1;
    int s = connect_loopback(sv.port);
    if (s < 0) {
        snprintf(err, 256, "connect: %s", strerror(errno));
        return -1;
    }
    cpu_set_t old;
    pthread_getaffinity_np(pthread_self(), sizeof old, &old);
    pin(client_cpu);
    char* buf = malloc(bytes);
    for (int i = 0; i < iters; ++i) {
        const double t0 = now_us();
        uint64_t req[2] = {(uint64_t)i * bytes, bytes};
        if (send(s, req, sizeof req, MSG_NOSIGNAL) != (ssize_t)sizeof req || recv_all(s, buf, bytes) != 0)
            break;
        out[i] = now_us() - t0;
    }
    pthread_setaffinity_np(pthread_self(), sizeof old, &old);
    free(buf);
    close(s);
    server_stop(&sv);
    return 0;
}

struct slot {
    _Atomic uint64_t word; /* tag << 20 | count */
    char pad[56];
};

double bare_cache_hit_ns(uint64_t iters, uint32_t slots) {
    struct slot* s = aligned_alloc(64, sizeof(struct slot) * slots);
    char* data = malloc((size_t)slots * 64);
    for (uint32_t i = 0; i < slots; ++i) atomic_store(&s[i].word, (uint64_t)(i + 1) << 20);
    volatile char sink = 0;
    const double t0 = now_us();
    uint64_t b = 0;
    for (uint64_t i = 0; i < iters; ++i) {
        b = (b * 1103515245u + 12345u) & 0xffffff;
        const uint32_t k = (uint32_t)(b % slots);
        const uint64_t tag = (uint64_t)(k + 1) << 20;
        uint64_t w = atomic_load_explicit(&s[k].word, memory_order_acquire);
        while ((w & ~(uint64_t)0xfffff) == tag &&
               !atomic_compare_exchange_weak_explicit(&s[k].word, &w, w + 1, memory_order_acquire,
                                                      memory_order_relaxed)) {
        }
        sink += data[(size_t)k * 64];
        atomic_fetch_sub_explicit(&s[k].word, 1, memory_order_release);
    }
    const double ns = (now_us() - t0) * 1e3 / (double)iters;
    (void)sink;
    free(s);
    free(data);
    return ns;
}

double bare_plain_load_ns(const uint8_t* data, uint64_t bytes, uint64_t iters) {
    volatile uint64_t sink = 0;
    uint64_t x = 88172645463325252ull, acc = 0;
    const double t0 = now_us();
    for (uint64_t i = 0; i < iters; ++i) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        acc += data[x % bytes];
    }
    sink = acc;
    (void)sink;
    return (now_us() - t0) * 1e3 / (double)iters;
}
