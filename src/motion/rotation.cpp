#include "gesturegru/motion/rotation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "gesturegru/util/error.h"

namespace gesturegru::motion {

AxisOrder AxisOrder::parse(std::string_view letters) {
  AxisOrder o;
  o.size = 0;
  if (letters.size() > 3) throw ConfigError("rotation order '" + std::string(letters) + "': at most three axes");
  for (char ch : letters) {
    int a = -1;
    if (ch == 'x' || ch == 'X') a = 0;
    if (ch == 'y' || ch == 'Y') a = 1;
    if (ch == 'z' || ch == 'Z') a = 2;
    if (a < 0) throw ConfigError("rotation order '" + std::string(letters) + "': expected letters X, Y, Z");
    for (int i = 0; i < o.size; ++i) {
      if (o.axes[i] == a) throw ConfigError("rotation order '" + std::string(letters) + "': repeated axis");
    }
    o.axes[o.size++] = a;
  }
  return o;
}

AxisOrder AxisOrder::of_joint(const Joint& joint) {
  return JointChannelLayout::of_joint(joint).order;
}

std::string AxisOrder::to_string() const {
  std::string s;
  for (int i = 0; i < size; ++i) s += static_cast<char>('X' + axes[i]);
  return s;
}

bool AxisOrder::operator==(const AxisOrder& o) const {
  return size == o.size && std::equal(axes.begin(), axes.begin() + size, o.axes.begin());
}

static_assert(static_cast<int>(Channel::kXrotation) == 3 && kChannelCount == 6, "of_joint: axis = value % 3");

JointChannelLayout JointChannelLayout::of_joint(const Joint& joint) {
  JointChannelLayout l;
  l.order.size = 0;
  for (size_t k = 0; k < joint.channels.size(); ++k) {
    const Channel c = joint.channels[k];
    const int axis = static_cast<int>(c) % 3;  // Channel lists X, Y, Z positions, then X, Y, Z rotations
    if (!is_rotation(c)) {
      l.position_column[axis] = static_cast<int>(k);
      continue;
    }
    l.rotation_column[l.order.size] = static_cast<int>(k);
    l.order.axes[l.order.size++] = axis;
  }
  return l;
}

template <typename T>
T deg2rad(T degrees) {
  return degrees * static_cast<T>(M_PI / 180.0);
}
template <typename T>
T rad2deg(T radians) {
  return radians * static_cast<T>(180.0 / M_PI);
}

template <typename T>
Matrix3<T> axis_rotation(int axis, T angle) {
  const T c = std::cos(angle), s = std::sin(angle);
  const int p = (axis + 1) % 3, q = (axis + 2) % 3;
  Matrix3<T> R = Matrix3<T>::Zero();
  R(axis, axis) = 1;
  R(p, p) = c;
  R(q, q) = c;
  R(q, p) = s;
  R(p, q) = -s;
  return R;
}

template <typename T>
Matrix3<T> euler_to_matrix(const AxisOrder& order, const T* angles) {
  Matrix3<T> R = Matrix3<T>::Identity();
  for (int i = 0; i < order.size; ++i) R = R * axis_rotation(order.axes[i], angles[i]);
  return R;
}

template <typename T>
Quaternion<T> euler_to_quaternion(const AxisOrder& order, const T* angles) {
  Quaternion<T> q = Quaternion<T>::Identity();
  for (int i = 0; i < order.size; ++i) {
    Vector3<T> axis = Vector3<T>::Zero();
    axis[order.axes[i]] = 1;
    q = q * Quaternion<T>(Eigen::AngleAxis<T>(angles[i], axis));
  }
  return q;
}

namespace {

constexpr double kTwoPi = 2.0 * M_PI;

// +1 when (i, j, k) is a cyclic permutation of (X, Y, Z).
int parity(int i, int j) { return (j == (i + 1) % 3) ? 1 : -1; }

int remaining_axis(int i, int j) { return 3 - i - j; }

// Angle of the rotation about `axis` nearest R (exact when R is such a rotation).
template <typename T>
T single_axis_angle(int axis, const Matrix3<T>& R) {
  const int p = (axis + 1) % 3, q = (axis + 2) % 3;
  return std::atan2(R(q, p) - R(p, q), R(p, p) + R(q, q));
}

template <typename T>
T gimbal_threshold() {
  // Below this cos(middle) the first/last split is ill-conditioned; treat as locked.
  return std::is_same<T, float>::value ? T(1e-4) : T(1e-9);
}

// Three-axis Tait-Bryan decomposition R = Ri(a) Rj(b) Rk(c). Returns true at gimbal lock.
template <typename T>
bool tait_bryan(int i, int j, const Matrix3<T>& R, T* a, T* b, T* c) {
  const int k = remaining_axis(i, j);
  const T s = static_cast<T>(parity(i, j));
  const T cb = std::sqrt(R(i, i) * R(i, i) + R(i, j) * R(i, j));
  *b = std::atan2(s * R(i, k), cb);
  if (cb > gimbal_threshold<T>()) {
    *a = std::atan2(-s * R(j, k), R(k, k));
    *c = std::atan2(-s * R(i, j), R(i, i));
    return false;
  }
  // Ri(a) Rj(b) e_j = Ri(a) e_j: column j gives a once c is fixed at 0.
  *c = 0;
  *a = std::atan2(s * R(k, j), R(j, j));
  return true;
}

// R = Ri(a) Rj(b): column j is Ri(a) e_j; then Rj(b) = Ri(-a) R.
template <typename T>
void two_axis(int i, int j, const Matrix3<T>& R, T* a, T* b) {
  const int k = remaining_axis(i, j);
  const T s = static_cast<T>(parity(i, j));
  *a = std::atan2(s * R(k, j), R(j, j));
  *b = single_axis_angle(j, Matrix3<T>(axis_rotation(i, -*a) * R));
}

template <typename T>
T unwrap_near(T angle, T previous) {
  const T k = std::round((previous - angle) / static_cast<T>(kTwoPi));
  return angle + k * static_cast<T>(kTwoPi);
}

}  // namespace

template <typename T>
void matrix_to_euler(const AxisOrder& order, const Matrix3<T>& R, T* angles) {
  if (order.size == 3) {
    tait_bryan(order.axes[0], order.axes[1], R, &angles[0], &angles[1], &angles[2]);
  } else if (order.size == 2) {
    two_axis(order.axes[0], order.axes[1], R, &angles[0], &angles[1]);
  } else if (order.size == 1) {
    angles[0] = single_axis_angle(order.axes[0], R);
  }
}

namespace {

template <typename T>
void euler_near(const AxisOrder& order, const Matrix3<T>& R, const T* previous, T* angles, bool switch_solution) {
  const T pi = static_cast<T>(M_PI);
  if (order.size == 3) {
    T a, b, c;
    const bool locked = tait_bryan(order.axes[0], order.axes[1], R, &a, &b, &c);
    if (locked) {
      // Only a + sigma * c is determined; find sigma, then split the combination so that both
      // angles move as little as possible from the previous frame.
      const T t = T(0.5);
      const T trial[3] = {a - t, b, t};
      const T sigma = (euler_to_matrix(order, trial) - R).norm() < T(1e-3) ? T(1) : T(-1);
      const T prev_sum = previous[0] + sigma * previous[2];
      const T sum = unwrap_near(a, prev_sum);
      const T half = (sum - prev_sum) / 2;
      angles[0] = previous[0] + half;
      angles[1] = unwrap_near(b, previous[1]);
      angles[2] = previous[2] + sigma * half;
      return;
    }
    // The two solutions (a, b, c) and (a + pi, pi - b, c + pi), each unwrapped by 2 pi.
    T best = std::numeric_limits<T>::infinity();
    const T cand[2][3] = {{a, b, c}, {a + pi, pi - b, c + pi}};
    for (int s = 0; s < (switch_solution ? 2 : 1); ++s) {
      const auto& x = cand[s];
      T y[3], d = 0;
      for (int n = 0; n < 3; ++n) {
        y[n] = unwrap_near(x[n], previous[n]);
        d += (y[n] - previous[n]) * (y[n] - previous[n]);
      }
      if (d < best) {
        best = d;
        for (int n = 0; n < 3; ++n) angles[n] = y[n];
      }
    }
    return;
  }
  matrix_to_euler(order, R, angles);
  for (int n = 0; n < order.size; ++n) angles[n] = unwrap_near(angles[n], previous[n]);
}

}  // namespace

template <typename T>
void matrix_to_euler_near(const AxisOrder& order, const Matrix3<T>& R, const T* previous, T* angles) {
  euler_near(order, R, previous, angles, true);
}

template <typename T>
void matrix_to_euler_unwrapped(const AxisOrder& order, const Matrix3<T>& R, const T* previous, T* angles) {
  euler_near(order, R, previous, angles, false);
}

template <typename T>
Matrix3<T> expmap_to_matrix(const Vector3<T>& r) {
  const T t2 = r.squaredNorm();
  const T t = std::sqrt(t2);
  T A, B;  // sin(t)/t and (1 - cos(t))/t^2
  if (t < T(1e-4)) {
    A = 1 - t2 / 6;
    B = T(0.5) - t2 / 24;
  } else {
    A = std::sin(t) / t;
    B = (1 - std::cos(t)) / t2;
  }
  Matrix3<T> K;
  K << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  return Matrix3<T>::Identity() + A * K + B * K * K;
}

template <typename T>
Quaternion<T> expmap_to_quaternion(const Vector3<T>& r) {
  const T t2 = r.squaredNorm();
  const T t = std::sqrt(t2);
  const T s = t < T(1e-4) ? T(0.5) - t2 / 48 : std::sin(t / 2) / t;  // sin(t/2)/t
  Quaternion<T> q;
  q.w() = std::cos(t / 2);
  q.vec() = s * r;
  return q;
}

template <typename T>
Vector3<T> quaternion_to_expmap(const Quaternion<T>& q_in) {
  Quaternion<T> q = q_in.normalized();
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // angle in [0, pi]
  const T n = q.vec().norm();
  if (n < std::numeric_limits<T>::epsilon()) return q.vec() * (T(2) / q.w());
  const T theta = 2 * std::atan2(n, q.w());
  return q.vec() * (theta / n);
}

template <typename T>
Vector3<T> matrix_to_expmap(const Matrix3<T>& R) {
  return quaternion_to_expmap(Quaternion<T>(R));
}

template <typename T>
Vector3<T> nearest_equivalent_expmap(const Vector3<T>& r, const Vector3<T>& previous) {
  const T tiny = std::numeric_limits<T>::epsilon();
  T theta = r.norm();
  Vector3<T> axis;
  if (theta > tiny) {
    axis = r / theta;
  } else {
    const T pn = previous.norm();
    if (pn <= tiny) return r;
    axis = previous / pn;  // identity: any multiple of 2 pi along any axis; take the previous axis
    theta = 0;
  }
  const T two_pi = static_cast<T>(kTwoPi);
  const T k = std::round((axis.dot(previous) - theta) / two_pi);
  if (k == 0) return r;
  return axis * (theta + k * two_pi);
}

template <typename T>
Vector3<T> martinez_euler_from_expmap(const Vector3<T>& r) {
  const Matrix3<T> R = expmap_to_matrix(r);
  Vector3<T> e;
  if (R(0, 2) == 1 || R(0, 2) == -1) {  // his exact-equality test for gimbal lock
    const T delta = std::atan2(R(0, 1), R(0, 2));
    e[2] = 0;
    e[1] = R(0, 2) == -1 ? static_cast<T>(M_PI / 2) : static_cast<T>(-M_PI / 2);
    e[0] = delta;
  } else {
    e[1] = -std::asin(R(0, 2));
    const T c = std::cos(e[1]);
    e[0] = std::atan2(R(1, 2) / c, R(2, 2) / c);
    e[2] = std::atan2(R(0, 1) / c, R(0, 0) / c);
  }
  return e;
}

#define GESTUREGRU_INSTANTIATE_ROTATION(T)                                                      \
  template T deg2rad<T>(T);                                                                     \
  template T rad2deg<T>(T);                                                                     \
  template Matrix3<T> axis_rotation<T>(int, T);                                                 \
  template Matrix3<T> euler_to_matrix<T>(const AxisOrder&, const T*);                           \
  template Quaternion<T> euler_to_quaternion<T>(const AxisOrder&, const T*);                    \
  template void matrix_to_euler<T>(const AxisOrder&, const Matrix3<T>&, T*);                    \
  template void matrix_to_euler_near<T>(const AxisOrder&, const Matrix3<T>&, const T*, T*);     \
  template void matrix_to_euler_unwrapped<T>(const AxisOrder&, const Matrix3<T>&, const T*, T*); \
  template Matrix3<T> expmap_to_matrix<T>(const Vector3<T>&);                                   \
  template Quaternion<T> expmap_to_quaternion<T>(const Vector3<T>&);                            \
  template Vector3<T> matrix_to_expmap<T>(const Matrix3<T>&);                                   \
  template Vector3<T> quaternion_to_expmap<T>(const Quaternion<T>&);                            \
  template Vector3<T> nearest_equivalent_expmap<T>(const Vector3<T>&, const Vector3<T>&);       \
  template Vector3<T> martinez_euler_from_expmap<T>(const Vector3<T>&);

GESTUREGRU_INSTANTIATE_ROTATION(float)
GESTUREGRU_INSTANTIATE_ROTATION(double)

}  // namespace gesturegru::motion
