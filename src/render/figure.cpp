#include "gesturegru/render/figure.h"
#include "gesturegru/util/text.h"

#include <algorithm>
#include <cmath>

namespace gesturegru::render {

void Figure::sample(double t, Eigen::Matrix3Xd* out) const {
  const int F = num_frames(), P = num_points();
  out->resize(3, P);
  if (F == 0) {
    out->setConstant(std::numeric_limits<double>::quiet_NaN());
    return;
  }
  double f = t * fps;
  const double nearest = std::round(f);
  if (std::abs(f - nearest) < 1e-6) f = nearest;  // exact frames when the rates agree
  f = std::clamp(f, 0.0, static_cast<double>(F - 1));
  const int i0 = static_cast<int>(std::floor(f));
  const int i1 = std::min(i0 + 1, F - 1);
  const double a = f - i0;
  for (int p = 0; p < P; ++p) {
    for (int k = 0; k < 3; ++k) {
      const double v0 = points(i0, 3 * p + k);
      (*out)(k, p) = a == 0.0 ? v0 : v0 + a * (points(i1, 3 * p + k) - v0);
    }
  }
}

Side side_of(const std::string& name) {
  const std::string lower = lowercase(name);
  if (lower.find("left") != std::string::npos) return Side::kLeft;
  if (lower.find("right") != std::string::npos) return Side::kRight;
  return Side::kCentre;
}

}  // namespace gesturegru::render
