// ReadMark: what a reader notes before it reads voxels through a DSM, so that afterwards it can
// ask whether anything it read in between may have been zeros standing in for a brick that
// could not be had (an owner gone or not answering, and no fallback: docs/dsm.md "Failures").
// The renderer takes one before each subtask and drops the task's pixels when the answer is
// yes (cluster/worker.h), so an unreadable voxel never reaches an image.
//
// How the DSMs keep the answer exact. Every zero-filled stand-in bumps the DSM's failure
// sequence number *before* any reader can see it, on the thread that resolves the fault or
// miss. The object DSM never keeps a stand-in: the slot is emptied when its one pin goes, so
// every later acquire of the brick fails again (and bumps the number again). The page DSM
// must map zeros to release a faulting thread; it counts such units as "stale" while they are
// mapped and unmaps them again shortly after (PageDsmConfig::poisonGraceMs), so a later touch
// faults and fails again. Hence: a reader that read a stand-in either started before it was
// counted (the sequence number changed) or started while it was mapped (the mark is stale).
// The answer is conservative across threads (another thread's failure taints a task that ran
// at the same time), never optimistic.
//
// A plain value; thread-safe to copy.
#pragma once

#include <cstdint>

namespace vmdsm::dsm {

struct ReadMark {
    uint64_t failures = 0;  // the DSM's failure sequence number when the mark was taken
    bool stale = false;     // a zero-filled stand-in was mapped at that moment (page DSM)
};

}  // namespace vmdsm::dsm
