/* The lock-free single-producer rings the real-time side publishes into (internal.h). */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <string.h>

#include "internal.h"

int ring_init(ring *r, size_t slot_size, uint64_t min_entries) {
    uint64_t cap = 64;
    while (cap - 1 < min_entries) cap <<= 1;
    r->slots = calloc(cap, slot_size);
    if (r->slots == NULL) return -1;
    /* touch every page now (non-RT): the real-time side must never take a page fault */
    memset(r->slots, 0, cap * slot_size);
    r->slot_size = slot_size;
    r->cap = cap;
    r->mask = cap - 1;
    atomic_init(&r->head, 0);
    return 0;
}

void ring_free(ring *r) {
    free(r->slots);
    r->slots = NULL;
    r->cap = r->mask = 0;
}

void ring_reset(ring *r) { atomic_store_explicit(&r->head, 0, memory_order_release); }

uint64_t ring_oldest(ring *r) {
    uint64_t h = ring_head(r);
    return h > r->cap - 1 ? h - (r->cap - 1) : 0;
}

int ring_read(ring *r, uint64_t seq, void *out) {
    uint64_t h = atomic_load_explicit(&r->head, memory_order_acquire);
    if (seq >= h) return RING_NOT_YET;
    if (h - seq > r->cap - 1) return RING_GONE;
    memcpy(out, r->slots + (seq & r->mask) * r->slot_size, r->slot_size);
    atomic_thread_fence(memory_order_acquire);
    uint64_t h2 = atomic_load_explicit(&r->head, memory_order_relaxed);
    if (h2 - seq > r->cap - 1) return RING_GONE;  /* overwritten while we copied */
    return RING_OK;
}
