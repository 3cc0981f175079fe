#include "geomr/normals/plane_tracker.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"

namespace geomr {

namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

}  // namespace

void PlaneTrackerOptions::validate() const {
  detection.validate();
  const auto fail = [](const std::string& what) {
    throw PreconditionError("PlaneTrackerOptions: " + what);
  };
  if (detectEvery < 1) fail("detectEvery must be at least 1");
  if (!(matchAngleDeg > 0.0 && matchAngleDeg < 90.0)) fail("matchAngleDeg must be in (0, 90)");
  if (!(matchDistance > 0.0) || !std::isfinite(matchDistance)) {
    fail("matchDistance must be > 0 metres");
  }
  if (historyFrames < 1) fail("historyFrames must be at least 1");
  if (maxMissedFrames < 0) fail("maxMissedFrames must be >= 0");
}

PlaneTracker::PlaneTracker(const PlaneTrackerOptions& options) : mOptions(options) {
  mOptions.validate();
}

void PlaneTracker::reset() {
  mTracks.clear();
  mFrame = 0;
  mNextId = 0;
  mPosed.reset();
}

int PlaneTracker::observe(const Plane& observation) {
  const double cosMatch = std::cos(mOptions.matchAngleDeg * kDegToRad);
  PlaneTrack* best = nullptr;
  double bestCos = cosMatch;
  for (PlaneTrack& track : mTracks) {
    const double c = track.plane.normal.dot(observation.normal);
    if (c < bestCos) continue;
    if (std::abs(track.plane.distance(observation.centroid)) > mOptions.matchDistance) continue;
    best = &track;
    bestCos = c;
  }
  if (best) {
    fuse(*best, observation);
    return best->plane.id;
  }
  PlaneTrack track;
  track.plane = observation;
  track.plane.id = mNextId++;
  track.weight = static_cast<double>(std::max<std::size_t>(observation.inliers, 1));
  track.lastSeen = mFrame;
  track.observations = 1;
  mTracks.push_back(track);
  return track.plane.id;
}

void PlaneTracker::fuse(PlaneTrack& track, const Plane& observation) const {
  // Running mean of the plane through the weighted centroid; the weight is capped so a track
  // that moves (no poses, moving camera) follows within about historyFrames observations.
  const double w = static_cast<double>(std::max<std::size_t>(observation.inliers, 1));
  Plane& p = track.plane;
  const double total = track.weight + w;
  Eigen::Vector3d n = p.normal * track.weight + observation.normal * w;
  n *= 1.0 / n.norm();
  const Eigen::Vector3d centroid =
      (p.centroid * track.weight + observation.centroid * w) * (1.0 / total);
  p.normal = n;
  p.offset = -n.dot(centroid);
  p.centroid = centroid;
  p.inliers = observation.inliers;
  p.rmsDistance = observation.rmsDistance;
  track.weight = std::min(total, w * mOptions.historyFrames);
  track.lastSeen = mFrame;
  ++track.observations;
}

PlaneDetection PlaneTracker::update(const cv::Mat& depth, const CameraIntrinsics& k,
                                    const std::optional<RigidTransform>& cameraToWorld) {
  if (mPosed && *mPosed != cameraToWorld.has_value()) {
    throw PreconditionError("PlaneTracker: frames with and without poses are mixed (frame " +
                            std::to_string(mFrame) + ")");
  }
  mPosed = cameraToWorld.has_value();
  const RigidTransform toTrack = cameraToWorld.value_or(RigidTransform::identity());
  const RigidTransform toCamera = toTrack.inverse();
  const PlaneDetectionOptions& det = mOptions.detection;

  const bool detect = mFrame % mOptions.detectEvery == 0 || mTracks.empty();
  double detectMs = 0.0;
  if (detect) {
    const PlaneDetection found = detectPlanes(depth, k, det);
    detectMs = found.detectMs;
    for (const Plane& plane : found.planes) observe(plane.transformed(toTrack));
  }

  // Every live track, predicted into this frame, labels its pixels; the least-squares planes of
  // those pixels are the observations of the frames between detections.
  const Stopwatch labelling;
  std::vector<Plane> predicted;
  predicted.reserve(mTracks.size());
  for (const PlaneTrack& track : mTracks) predicted.push_back(track.plane.transformed(toCamera));
  std::vector<Plane> refitted;
  PlaneDetection out;
  out.labels = labelPlanes(depth, k, predicted, det, detect ? nullptr : &refitted);
  if (!detect) {
    // The pixels were labelled by track i's prediction, so the refit belongs to track i.
    for (std::size_t i = 0; i < refitted.size(); ++i) {
      if (refitted[i].inliers < det.minInliers / 2) continue;
      fuse(mTracks[i], refitted[i].transformed(toTrack));
      const Plane smoothed = mTracks[i].plane.transformed(toCamera);
      predicted[i].normal = smoothed.normal;
      predicted[i].offset = smoothed.offset;
    }
  }

  // Output the visible tracks, ids kept, largest first; labels index the output list.
  std::vector<int> order;
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    if (predicted[i].inliers >= det.minInliers / 4) order.push_back(static_cast<int>(i));
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return predicted[a].inliers > predicted[b].inliers; });
  std::vector<int> rank(predicted.size(), -1);
  for (std::size_t r = 0; r < order.size(); ++r) {
    rank[order[r]] = static_cast<int>(r);
    Plane p = predicted[order[r]];
    p.id = mTracks[order[r]].plane.id;
    out.planes.push_back(p);
  }
  for (int v = 0; v < out.labels.rows; ++v) {
    int* l = out.labels.ptr<int>(v);
    for (int u = 0; u < out.labels.cols; ++u) l[u] = l[u] >= 0 ? rank[l[u]] : l[u];
  }

  // Without poses a track that is not seen for a while is gone; with poses planes are fixed in
  // the world and persist while out of view (bounded by count).
  const int frame = mFrame;
  if (!*mPosed) {
    mTracks.erase(std::remove_if(mTracks.begin(), mTracks.end(),
                                 [&](const PlaneTrack& t) {
                                   return frame - t.lastSeen > mOptions.maxMissedFrames;
                                 }),
                  mTracks.end());
  }
  const std::size_t maxTracks = 2 * det.maxPlanes;
  if (mTracks.size() > maxTracks) {
    std::stable_sort(mTracks.begin(), mTracks.end(), [](const PlaneTrack& a, const PlaneTrack& b) {
      return a.lastSeen != b.lastSeen ? a.lastSeen > b.lastSeen : a.weight > b.weight;
    });
    mTracks.resize(maxTracks);
  }
  out.detectMs = detectMs;
  out.labelMs = labelling.elapsedMs();
  ++mFrame;
  return out;
}

}  // namespace geomr
