#include "common/eval/baselines.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace motionsearch {

Eigen::MatrixXf SampleFrames(const FeatureMatrix& frames, double from_fps, double to_fps) {
  const int n = static_cast<int>(frames.rows());
  if (n == 0) return Eigen::MatrixXf(0, frames.cols());
  // Same frame count rule as Resample (motion/resample.h): frames at k / to_fps over the duration.
  const double duration = (n - 1) / from_fps;
  const int count = static_cast<int>(std::floor(duration * to_fps + 1e-9)) + 1;
  Eigen::MatrixXf out(count, frames.cols());
  for (int k = 0; k < count; ++k) {
    const long long src = std::llround(k * from_fps / to_fps);
    out.row(k) = frames.row(static_cast<int>(std::clamp<long long>(src, 0, n - 1)));
  }
  return out;
}

ProjectedTakes ProjectTakes(const std::vector<Eigen::MatrixXf>& takes, double variance_kept, int max_dims) {
  Eigen::Index rows = 0;
  for (const Eigen::MatrixXf& t : takes) rows += t.rows();
  Eigen::MatrixXf all(rows, takes.empty() ? 0 : takes[0].cols());
  rows = 0;
  for (const Eigen::MatrixXf& t : takes) {
    all.middleRows(rows, t.rows()) = t;
    rows += t.rows();
  }
  ProjectedTakes out{FitPca(all, variance_kept, max_dims), {}};
  out.takes.reserve(takes.size());
  for (const Eigen::MatrixXf& t : takes) out.takes.push_back(out.pca.Project(t));
  return out;
}

namespace {

// DTW over frames stored as columns. Two rolling rows of (cost, path length).
double DtwColumns(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b, double band_fraction) {
  const int n = static_cast<int>(a.cols()), m = static_cast<int>(b.cols());
  if (n == 0 || m == 0) return std::numeric_limits<double>::infinity();
  const int band = static_cast<int>(std::ceil(band_fraction * std::max(n, m))) + std::abs(n - m);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> prev(m, kInf), cur(m, kInf);
  std::vector<int> prev_len(m, 0), cur_len(m, 0);
  for (int i = 0; i < n; ++i) {
    const int lo = std::max(0, i - band), hi = std::min(m - 1, i + band);
    std::fill(cur.begin(), cur.end(), kInf);
    for (int j = lo; j <= hi; ++j) {
      const double cost = (a.col(i) - b.col(j)).norm();
      if (i == 0 && j == 0) {
        cur[0] = cost;
        cur_len[0] = 1;
        continue;
      }
      // Predecessors in a fixed order (diagonal first), so ties resolve the same way every time.
      double best = i > 0 && j > 0 ? prev[j - 1] : kInf;
      int len = i > 0 && j > 0 ? prev_len[j - 1] : 0;
      if (i > 0 && prev[j] < best) best = prev[j], len = prev_len[j];
      if (j > 0 && cur[j - 1] < best) best = cur[j - 1], len = cur_len[j - 1];
      cur[j] = best + cost;
      cur_len[j] = len + 1;
    }
    std::swap(prev, cur);
    std::swap(prev_len, cur_len);
  }
  return prev[m - 1] / prev_len[m - 1];
}

// Subsequence DTW over frames stored as columns: query a (n), take b (m).
// Rolling rows of (cost, start column of the path).
SubsequenceMatch SubsequenceColumns(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b) {
  const int n = static_cast<int>(a.cols()), m = static_cast<int>(b.cols());
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (n == 0 || m == 0) return {kInf, 0, 0};
  std::vector<double> prev(m), cur(m);
  std::vector<int> prev_start(m), cur_start(m);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const double cost = (a.col(i) - b.col(j)).norm();
      if (i == 0) {
        // Open start: the first query frame may begin the path at any take frame.
        cur[j] = cost;
        cur_start[j] = j;
        continue;
      }
      // Diagonal first, then vertical, then horizontal, so ties resolve the same way every time.
      double best = j > 0 ? prev[j - 1] : kInf;
      int start = j > 0 ? prev_start[j - 1] : 0;
      if (prev[j] < best) best = prev[j], start = prev_start[j];
      if (j > 0 && cur[j - 1] < best) best = cur[j - 1], start = cur_start[j - 1];
      cur[j] = best + cost;
      cur_start[j] = start;
    }
    std::swap(prev, cur);
    std::swap(prev_start, cur_start);
  }
  // Open end: the cheapest end; among equal ones the earliest.
  int end = 0;
  for (int j = 1; j < m; ++j) {
    if (prev[j] < prev[end]) end = j;
  }
  return {prev[end] / n, prev_start[end], end + 1};
}

}  // namespace

SubsequenceMatch SubsequenceDtw(const Eigen::MatrixXf& query, const Eigen::MatrixXf& take) {
  return SubsequenceColumns(query.transpose(), take.transpose());
}

double DtwDistance(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b, double band_fraction) {
  return DtwColumns(a.transpose(), b.transpose(), band_fraction);
}

DtwBaseline::DtwBaseline(const std::vector<Eigen::MatrixXf>& takes, double band_fraction)
    : band_fraction_(band_fraction) {
  takes_.reserve(takes.size());
  for (const Eigen::MatrixXf& t : takes) takes_.push_back(t.transpose());
}

std::vector<double> DtwBaseline::Distances(const Eigen::MatrixXf& query) const {
  const Eigen::MatrixXf q = query.transpose();
  std::vector<double> out;
  out.reserve(takes_.size());
  for (const Eigen::MatrixXf& t : takes_) out.push_back(DtwColumns(q, t, band_fraction_));
  return out;
}

std::vector<SubsequenceMatch> DtwBaseline::Subsequences(const Eigen::MatrixXf& query) const {
  const Eigen::MatrixXf q = query.transpose();
  std::vector<SubsequenceMatch> out;
  out.reserve(takes_.size());
  for (const Eigen::MatrixXf& t : takes_) out.push_back(SubsequenceColumns(q, t));
  return out;
}

Eigen::MatrixXf WindowVectors(const Eigen::MatrixXf& frames, int window, int hop) {
  const int n = static_cast<int>(frames.rows()), dims = static_cast<int>(frames.cols());
  const int count = n < window ? 1 : (n - window) / hop + 1;
  Eigen::MatrixXf out(window * dims, count);
  for (int w = 0; w < count; ++w) {
    for (int f = 0; f < window; ++f) {
      const int src = std::min(w * hop + f, n - 1);
      out.col(w).segment(f * dims, dims) = frames.row(src).transpose();
    }
  }
  return out;
}

WindowNnBaseline::WindowNnBaseline(const std::vector<Eigen::MatrixXf>& takes, int window_frames, int hop_frames)
    : window_frames_(window_frames), hop_frames_(hop_frames) {
  std::vector<Eigen::MatrixXf> per_take;
  offsets_.push_back(0);
  for (const Eigen::MatrixXf& t : takes) {
    take_frames_.push_back(static_cast<int>(t.rows()));
    per_take.push_back(WindowVectors(t, window_frames, hop_frames));
    offsets_.push_back(offsets_.back() + static_cast<int>(per_take.back().cols()));
  }
  windows_.resize(per_take.empty() ? 0 : per_take[0].rows(), offsets_.back());
  for (size_t t = 0; t < per_take.size(); ++t) windows_.middleCols(offsets_[t], per_take[t].cols()) = per_take[t];
}

std::vector<double> WindowNnBaseline::Distances(const Eigen::MatrixXf& query) const {
  std::vector<double> out;
  for (const SubsequenceMatch& m : Locate(query)) out.push_back(m.distance);
  return out;
}

std::vector<SubsequenceMatch> WindowNnBaseline::Locate(const Eigen::MatrixXf& query) const {
  const Eigen::MatrixXf q = WindowVectors(query, window_frames_, hop_frames_);
  const int query_frames = static_cast<int>(query.rows());
  std::vector<SubsequenceMatch> out(num_takes());
  std::vector<float> best_pair(num_takes(), std::numeric_limits<float>::infinity());
  for (int w = 0; w < q.cols(); ++w) {
    // Direct differences rather than |a|^2 + |b|^2 - 2ab, so that identical windows give exactly 0.
    const Eigen::RowVectorXf d2 = (windows_.colwise() - q.col(w)).colwise().squaredNorm();
    for (int t = 0; t < num_takes(); ++t) {
      Eigen::Index nearest = 0;
      const float d = d2.segment(offsets_[t], offsets_[t + 1] - offsets_[t]).minCoeff(&nearest);
      out[t].distance += std::sqrt(d);
      if (d < best_pair[t]) {
        best_pair[t] = d;
        const int begin = static_cast<int>(nearest) * hop_frames_ - w * hop_frames_;
        out[t].begin = std::clamp(begin, 0, take_frames_[t]);
        out[t].end = std::clamp(begin + query_frames, out[t].begin, take_frames_[t]);
      }
    }
  }
  for (SubsequenceMatch& m : out) m.distance /= q.cols();
  return out;
}

}  // namespace motionsearch
