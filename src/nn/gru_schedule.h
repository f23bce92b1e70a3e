// How a GRU's time loop is divided among threads (docs/nn.md, "Threads", has the measurements
// behind these choices).
//
// Two ways to split a step of B rows and H hidden units over a team of n threads:
//   - by batch rows: thread i owns rows [B i / n, B (i + 1) / n) and runs the whole time loop for
//     them over all of W_hh's packed panels, with no synchronisation inside the loop. Used for
//     whole sequences and the decoder when B >= 2 n;
//   - by hidden units: thread i owns the units chunk_of(H, n, i) of every gate (its rows of W_hh,
//     then their gate arithmetic); every step is a fork/join (forward) or needs a barrier
//     (backward). Used by Gru::step() / backward_step(), which run one step of all rows at a time,
//     when the team has more than one thread (it is slow when the cores are shared).
// Smaller batches and small layers run on one thread.
#pragma once

#include <algorithm>

namespace gesturegru::nn::detail {

// Units per thread are multiples of this (a cache line of floats), except the last chunk.
constexpr int kChunkAlign = 16;
// Below this many hidden units the fork/join costs more than it saves.
constexpr int kMinParallelHidden = 256;

// Threads of the time loop of a layer with `hidden` units at batch `batch`, given `threads`
// available: all of them when the batch can be split by rows (>= 2 rows per thread), else 1.
inline int gru_team_size(int hidden, int batch, int threads) {
  return hidden >= kMinParallelHidden && batch >= 2 * threads ? threads : 1;
}

// Whether a team of `team` threads splits a batch of `batch` rows by rows (see above; team sizes
// from gru_team_size() > 1 always do).
inline bool gru_split_rows(int team, int batch) { return team > 1 && batch >= 2 * team; }

// Rows [*begin, *end) of a batch of `batch` rows for row thread i of `team`.
inline void rows_of(int batch, int team, int i, int* begin, int* end) {
  *begin = batch * i / team;
  *end = batch * (i + 1) / team;
}

// Units [*begin, *end) of [0, n) for thread i of `parts` (chunks aligned to kChunkAlign).
inline void chunk_of(int n, int parts, int i, int* begin, int* end) {
  int per = (n + parts - 1) / parts;
  per = (per + kChunkAlign - 1) / kChunkAlign * kChunkAlign;
  *begin = std::min(n, i * per);
  *end = std::min(n, *begin + per);
}

}  // namespace gesturegru::nn::detail
