#include "common/segment/ppca_segmenter.h"

#include <algorithm>
#include <limits>
#include <vector>

#include <Eigen/Eigenvalues>

#include "common/util/check.h"

// The cut rule. From a segment start s, H is evaluated at
// k = s + min_length, s + min_length + step, ... giving h_0, h_1, ...
// The valley before h_j is min(h_0 .. h_{j-1}), the running minimum since s.
// h_j is a peak if h_j - valley > threshold and h_j >= h_{j+1} .. h_{j+m},
// the next m = max(1, window / (2 step)) evaluations; the first peak cuts at
// its k, and h_0 (no valley before it) never cuts. Why m: before a change, H
// rises over about `window` frames as new frames enter the look-ahead, and a
// single unusual frame can dip it on the way. Comparing with one successor
// only then cuts 2-5 frames early (8% of the changes in streams like the
// tests', window 6; a third with window 10); half a window of successors
// finds the top. Longer confirmation starts to miss changes by preferring a
// later, higher H.
//
// The end of the stream. H(k) is evaluated only while the whole window fits,
// k + window <= rows: a mean over fewer frames would be noisier than the
// rest. So a candidate k needs k + m * step + window <= rows, and a change
// closer to the end starts no segment.
//
// The lengths. A cut at k needs min_length <= k - s <= max_length and leaves
// at least min_length frames after it. With no peak, the segment is cut at
// s + max_length, moved back to rows - min_length when that would leave a
// shorter tail. Hence every segment is within [min_length, max_length],
// except a stream shorter than min_length (one segment), and, only when
// max_length < 2 * min_length, a last segment that cannot be both.
//
// The model. Fits are on few frames (short segments) in up to ~24 dims, so
// the scatter of [s, k) has rank below k - s and usually below the dimension.
// Frames are therefore held in coordinates of an orthonormal basis of their
// span (relative to frame s, grown by Gram-Schmidt as frames arrive). The
// eigen-decomposition is of the span's q x q covariance, q <= min(k - s - 1, d),
// instead of d x d; the d - q directions outside the span have eigenvalue 0
// and count as discarded. The covariance is the population one (divided by
// the number of frames), as in the maximum-likelihood PPCA fit.

namespace motionsearch {
namespace {

// Spans up to this many dims use fixed-capacity Eigen types, so that neither
// the updates nor the eigen solver touch the heap; larger ones fall back to
// dynamic types.
constexpr int kFixedCapacity = 32;

// The part of a frame outside the current span becomes a new basis direction
// only above this fraction of the frame's offset: below it, it is rounding
// (a repeated or constant frame), and normalizing it would give a direction
// that is not orthogonal to the basis.
constexpr double kNewDirectionTolerance = 1e-9;

// The PPCA fit of the frames added since Reset, kept in span coordinates.
template <int kCapacity>
class SpanPpca {
 public:
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kCapacity, kCapacity>;
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kCapacity, 1>;

  // `capacity` bounds the span: at least min(d, the most frames ever fitted - 1).
  SpanPpca(const Eigen::Ref<const Eigen::MatrixXf>& frames, const PpcaSegmenterParams& params, int capacity)
      : frames_(frames),
        params_(params),
        dims_(static_cast<int>(frames.cols())),
        capacity_(capacity),
        origin_(dims_),
        offset_(dims_),
        residual_(dims_),
        basis_(dims_, capacity),
        sum_(capacity),
        mean_(capacity),
        coords_(capacity),
        correction_(capacity),
        centred_(capacity),
        inverse_variance_(capacity),
        scatter_(capacity, capacity),
        covariance_(capacity, capacity),
        solver_(capacity) {}

  // Empties the fit; `frame` becomes the origin of the coordinates.
  void Reset(int frame) {
    origin_ = frames_.row(frame).transpose().cast<double>();
    span_ = 0;
    count_ = 0;
  }

  // Adds a frame to the fit: its coordinates, then rank-1 updates of the sum and scatter.
  void Add(int frame) {
    Project(frame);  // the part outside the span is needed as a vector here, not just its norm
    const auto basis = basis_.leftCols(span_);
    residual_ = offset_;
    residual_.noalias() -= basis * coords_.head(span_);
    // A second Gram-Schmidt pass: one alone loses orthogonality when the residual is small.
    correction_.head(span_).noalias() = basis.transpose() * residual_;
    residual_.noalias() -= basis * correction_.head(span_);
    coords_.head(span_) += correction_.head(span_);
    const double outside = residual_.norm();
    if (span_ < capacity_ && outside > kNewDirectionTolerance * offset_.norm()) AddDirection(outside);
    sum_.head(span_) += coords_.head(span_);
    scatter_.topLeftCorner(span_, span_).noalias() += coords_.head(span_) * coords_.head(span_).transpose();
    ++count_;
  }

  // The PPCA model of the frames added so far (at least one).
  void Fit() {
    const int q = span_;
    mean_.head(q) = sum_.head(q) / count_;
    kept_ = 0;
    double total = 0;
    double kept_variance = 0;
    if (q > 0) {
      covariance_.topLeftCorner(q, q) =
          scatter_.topLeftCorner(q, q) / count_ - mean_.head(q) * mean_.head(q).transpose();
      solver_.compute(covariance_.topLeftCorner(q, q));
      // Increasing order; rounding can make the smallest slightly negative.
      const auto& eigenvalues = solver_.eigenvalues();
      total = eigenvalues.cwiseMax(0.0).sum();
      // At least one direction stays noise, so sigma^2 is defined even when q == d.
      const int most = std::min(q, dims_ - 1);
      while (kept_ < most && kept_variance < params_.variance_kept * total) {
        const double lambda = std::max(0.0, eigenvalues(q - 1 - kept_));
        kept_variance += lambda;
        inverse_variance_(kept_) = 1.0 / std::max(lambda, params_.min_variance);
        ++kept_;
      }
    }
    // The discarded eigenvalues include the d - q zeros outside the span.
    const double noise = (total - kept_variance) / (dims_ - kept_);
    inverse_noise_ = 1.0 / std::max(noise, params_.min_variance);
  }

  // H: the mean Mahalanobis distance of frames [begin, end) under the model, per dimension.
  double MeanDistance(int begin, int end) {
    double sum = 0;
    for (int f = begin; f < end; ++f) sum += Distance(f);
    return sum / (static_cast<double>(end - begin) * dims_);
  }

 private:
  // Loads the frame's offset from the origin into offset_ and its span
  // coordinates into coords_; returns the squared norm of the offset's part
  // outside the span.
  double Project(int frame) {
    offset_ = frames_.row(frame).transpose().cast<double>() - origin_;
    coords_.head(span_).noalias() = basis_.leftCols(span_).transpose() * offset_;
    return std::max(0.0, offset_.squaredNorm() - coords_.head(span_).squaredNorm());
  }

  // Appends residual_ (of norm `norm`) to the basis. Earlier frames have no
  // component along it, so their sum and scatter entries there are zero.
  void AddDirection(double norm) {
    basis_.col(span_) = residual_ / norm;
    coords_(span_) = norm;
    sum_(span_) = 0;
    scatter_.row(span_).head(span_ + 1).setZero();
    scatter_.col(span_).head(span_ + 1).setZero();
    ++span_;
  }

  // d(x) = sum_i p_i^2 / lambda_i + (|x - m|^2 - sum_i p_i^2) / sigma^2, p_i = u_i . (x - m).
  double Distance(int frame) {
    const int q = span_;
    const double outside = Project(frame);
    centred_.head(q) = coords_.head(q) - mean_.head(q);
    double kept_part = 0;
    double explained = 0;
    for (int i = 0; i < kept_; ++i) {
      const double p = solver_.eigenvectors().col(q - 1 - i).dot(centred_.head(q));
      kept_part += p * p * inverse_variance_(i);
      explained += p * p;
    }
    const double unexplained = std::max(0.0, centred_.head(q).squaredNorm() - explained) + outside;
    return kept_part + unexplained * inverse_noise_;
  }

  const Eigen::Ref<const Eigen::MatrixXf>& frames_;
  const PpcaSegmenterParams& params_;
  const int dims_;
  const int capacity_;
  Eigen::VectorXd origin_;    // the first frame of the fit
  Eigen::VectorXd offset_;    // scratch: a frame minus origin_
  Eigen::VectorXd residual_;  // scratch: offset_ minus its projection on the span
  Eigen::MatrixXd basis_;     // d x capacity; the first span_ columns are orthonormal
  int span_ = 0;
  int count_ = 0;             // frames in the fit
  Vector sum_;                // of the fitted frames' coordinates
  Vector mean_;
  Vector coords_;             // scratch: a frame's span coordinates
  Vector correction_;         // scratch: the second Gram-Schmidt pass
  Vector centred_;            // scratch: coords_ minus mean_
  Vector inverse_variance_;   // 1 / lambda_i of the kept components, largest first
  Matrix scatter_;            // sum of coords coords^T over the fitted frames
  Matrix covariance_;
  Eigen::SelfAdjointEigenSolver<Matrix> solver_;
  int kept_ = 0;              // r
  double inverse_noise_ = 0;  // 1 / sigma^2
};

// How many evaluations after a candidate must not exceed it (see the top).
int ConfirmingEvaluations(const PpcaSegmenterParams& p) { return std::max(1, p.window / (2 * p.step)); }

// The end of the segment that starts at `start`, by the rule at the top. `h`
// receives the segment's values of H (scratch, reused across segments).
template <int kCapacity>
int NextBoundary(SpanPpca<kCapacity>& model, int start, int rows, const PpcaSegmenterParams& p,
                 std::vector<double>& h) {
  const int confirm = ConfirmingEvaluations(p);
  const int first = start + p.min_length;
  const int last_cut = std::min(start + p.max_length, rows - p.min_length);
  model.Reset(start);
  h.clear();
  int fitted = start;
  double valley = std::numeric_limits<double>::infinity();
  // Past last_cut, an evaluation is needed only to confirm a candidate.
  for (int k = first; k + p.window <= rows && k - confirm * p.step <= last_cut; k += p.step) {
    while (fitted < k) model.Add(fitted++);
    model.Fit();
    h.push_back(model.MeanDistance(k, k + p.window));
    // The candidate whose confirming evaluations are now all in; h_0 has no valley before it.
    const int c = static_cast<int>(h.size()) - 1 - confirm;
    if (c < 1) continue;
    valley = std::min(valley, h[c - 1]);
    const double later = *std::max_element(h.begin() + c + 1, h.end());
    if (h[c] - valley > p.threshold && h[c] >= later) return first + c * p.step;
  }
  if (rows - start <= p.max_length) return rows;
  return std::max(first, std::min(start + p.max_length, rows - p.min_length));
}

template <int kCapacity>
std::vector<int> Segment(const Eigen::Ref<const Eigen::MatrixXf>& frames, const PpcaSegmenterParams& params,
                         int capacity) {
  const int rows = static_cast<int>(frames.rows());
  SpanPpca<kCapacity> model(frames, params, capacity);
  std::vector<double> h;
  h.reserve((params.max_length + ConfirmingEvaluations(params) * params.step) / params.step + 1);
  std::vector<int> boundaries = {0};
  for (int start = 0; start < rows;) {
    start = NextBoundary(model, start, rows, params, h);
    boundaries.push_back(start);
  }
  return boundaries;
}

}  // namespace

std::vector<int> SegmentPpca(const Eigen::Ref<const Eigen::MatrixXf>& frames, const PpcaSegmenterParams& params) {
  MS_CHECK(params.window >= 1 && params.step >= 1 && params.min_length >= 1) << "PpcaSegmenterParams out of range";
  MS_CHECK(params.max_length >= params.min_length && params.min_variance > 0) << "PpcaSegmenterParams out of range";
  MS_CHECK(frames.cols() >= 1 || frames.rows() == 0) << "frames without frames columns";
  if (frames.rows() == 0) return {0};
  // A fit holds at most max_length + confirm * step frames (the last
  // candidate and the evaluations confirming it), so its span has fewer dims.
  const int most_fitted = params.max_length + ConfirmingEvaluations(params) * params.step;
  const int capacity = static_cast<int>(std::min<Eigen::Index>(frames.cols(), most_fitted - 1));
  if (capacity <= kFixedCapacity) return Segment<kFixedCapacity>(frames, params, capacity);
  return Segment<Eigen::Dynamic>(frames, params, capacity);
}

}  // namespace motionsearch
