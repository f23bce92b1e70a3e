// The one kind of flag that asks a long job to stop (the trainer between steps, the stream
// predictor between reads): an executable's signal handler sets it, the library only reads it.
#pragma once

#include <atomic>

namespace gesturegru::util {

using StopFlag = std::atomic<bool>;
// A signal handler may store only to a lock-free atomic (a volatile bool is not one: its write is
// not guaranteed to be seen by the thread that reads it).
static_assert(StopFlag::is_always_lock_free, "std::atomic<bool> must be lock-free to be set by a signal handler");

}  // namespace gesturegru::util
