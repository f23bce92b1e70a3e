// Small helpers shared by the nn sources (not part of the public interface): the shape text and
// check of error messages and the OpenMP thread index of the calling thread within its team.
#pragma once

#include "gesturegru/util/error.h"

#include <Eigen/Core>

#include <string>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace gesturegru::nn::detail {

// "rows x cols", as the shape errors print it.
inline std::string shape(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

// ConfigError "<what> is R x C, expected rows x cols<note>" unless `m` is rows x cols.
template <class M>
void check_shape(const char* what, const M& m, Eigen::Index rows, Eigen::Index cols, const char* note = "") {
  if (m.rows() != rows || m.cols() != cols) {
    throw ConfigError(std::string(what) + " is " + shape(m.rows(), m.cols()) + ", expected " + shape(rows, cols) +
                      note);
  }
}

// Index of the calling thread in its OpenMP team (0 outside a parallel region or without OpenMP).
inline int thread_index() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

// Threads of the calling thread's OpenMP team (1 outside a parallel region or without OpenMP).
inline int team_count() {
#ifdef _OPENMP
  return omp_get_num_threads();
#else
  return 1;
#endif
}

}  // namespace gesturegru::nn::detail
