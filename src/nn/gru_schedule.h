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
// Smaller batches and small layers run on one thread. gru_plan() picks the path of a pass
// (GruPath, gru.h); a layer's set_path() may ask for any path its shape and threads allow.
#pragma once

#include "common.h"
#include "gesturegru/nn/gru.h"
#include "gesturegru/util/error.h"

#include <algorithm>
#include <string>

namespace gesturegru::nn::detail {

// Units per thread are multiples of this (a cache line of floats), except the last chunk.
constexpr int kChunkAlign = 16;
// Below this many hidden units the fork/join costs more than it saves.
constexpr int kMinParallelHidden = 256;

struct GruPlan {
  GruPath path = GruPath::kSerial;  // never kAuto
  int team = 1;                     // threads of the time loop
};

// The plan of a pass: `asked` (kAuto: the rules above) for a layer of `hidden` units at batch
// `batch` with `threads` available. Throws ConfigError for a path the shape or threads cannot take.
inline GruPlan gru_plan(int hidden, int batch, int threads, GruPath asked) {
  auto refuse = [&](const char* what) {
    throw ConfigError(std::string("GRU: ") + what + ", got batch " + std::to_string(batch) + " and " +
                      std::to_string(threads) + " threads");
  };
  switch (asked) {
    case GruPath::kAuto:
      // Every thread when the batch can be split by rows (>= 2 rows per thread), else one.
      if (threads > 1 && hidden >= kMinParallelHidden && batch >= 2 * threads) return {GruPath::kBatchSplit, threads};
      return {batch == 1 ? GruPath::kSingleRow : GruPath::kSerial, 1};
    case GruPath::kSingleRow:
      if (batch != 1) refuse("the single-row path needs batch 1");
      return {asked, 1};
    case GruPath::kSerial:
      return {asked, 1};
    case GruPath::kHiddenSplit:
      if (threads < 2) refuse("the hidden-unit split needs 2 threads or more");
      return {asked, std::min(threads, hidden)};
    case GruPath::kBatchSplit:
      if (std::min(threads, batch) < 2) refuse("the batch split needs 2 rows and 2 threads or more");
      return {asked, std::min(threads, batch)};
  }
  return {};
}

// Rows [*begin, *end) of a batch of `batch` rows for row thread i of `team`.
inline void rows_of(int batch, int team, int i, int* begin, int* end) {
  *begin = batch * i / team;
  *end = batch * (i + 1) / team;
}

// Units [*begin, *end) of [0, n) for thread i of `parts` (chunks aligned to kChunkAlign unless
// that would leave the last part without units).
inline void chunk_of(int n, int parts, int i, int* begin, int* end) {
  int per = (n + parts - 1) / parts;
  const int aligned = (per + kChunkAlign - 1) / kChunkAlign * kChunkAlign;
  if (aligned * (parts - 1) < n) per = aligned;
  *begin = std::min(n, i * per);
  *end = std::min(n, *begin + per);
}

// Inside an OpenMP team: part(i, begin, count) for each non-empty part i of [0, n) split into
// `parts` by `split` (rows_of or chunk_of) that the calling thread owns (parts i, i + team, ...).
template <class Split, class Part>
inline void for_own_parts(Split split, int n, int parts, Part&& part) {
  for (int i = thread_index(); i < parts; i += team_count()) {
    int begin, end;
    split(n, parts, i, &begin, &end);
    if (end > begin) part(i, begin, end - begin);
  }
}

}  // namespace gesturegru::nn::detail
