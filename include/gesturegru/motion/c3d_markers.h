// The "markers" motion representation (declared in representation.h) and the signal helpers it
// is built from. Per frame the model sees the root's position (absolute, as a per-frame
// displacement, or not at all) followed by every selected marker's position relative to the root
// (a chosen root marker, or the centroid of the selected markers). See docs/c3d.md.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gesturegru/motion/c3d.h"

namespace gesturegru::motion::c3d {

// Fills every NaN run of each column group of 3 (one marker's x, y, z) by linear interpolation in
// time between the neighbouring valid frames; before the first and after the last valid frame
// the nearest valid value is held. Returns the markers (column / 3) that are never valid; their
// columns are left NaN.
std::vector<int> fill_gaps(Eigen::MatrixXd& positions);

// Linear interpolation from `rate_in` to `rate_out` (Hz) on the grid of resample.h: output frame
// k is at time k / rate_out, there are floor((F - 1) * rate_out / rate_in) + 1 of them (no frame
// is extrapolated). ConfigError for non-positive rates.
Eigen::MatrixXd resample_linear(const Eigen::MatrixXd& frames, double rate_in, double rate_out);

// Index of `wanted` among `labels`: an exact (case-insensitive) match first, otherwise the only
// label whose name after the last ':' matches wanted's (Vicon Nexus prefixes labels with the
// subject, "boite:gauche_ext", which differs between subjects). -1 when absent or ambiguous.
int match_label(const std::vector<std::string>& labels, const std::string& wanted);

}  // namespace gesturegru::motion::c3d
