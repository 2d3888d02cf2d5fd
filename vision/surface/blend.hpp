// Several projectors seen by one camera (seed 001, section 4.2): one display
// rectangle over the union of their coverages, and intensity blending where
// they overlap.
//
// Blend weights live on the camera image, where the projectors' light adds
// up: projector i's weight at camera point c is
//   alpha_i(c) = d_i(c) / sum_j d_j(c),
// d_i the distance from c to the edge of projector i's coverage (0 outside
// it), so the weights sum to one everywhere and each falls smoothly to zero
// at its own coverage's edge, where a small misregistration would otherwise
// show as a seam. The renderer multiplies the projector's 8-bit values by
// its mask m, and a projector's light goes as value^gamma, so the light of
// projector i is m_i^gamma times that of the unblended picture: the mask is
// m_i = alpha_i^(1 / gamma) (gamma-correct), and the lights sum to the
// picture's.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "vision/surface/mapping.hpp"

namespace keystone::vision::surface {

// The coverage outlines (cameraOutline) of each projector, camera px.
std::vector<std::vector<Eigen::Vector2d>> coverageOutlines(const std::vector<SurfaceMapping>& mappings);

// One blend mask per projector (CV_32FC1, its projector size, values in
// [0, 1]; 0 outside its corner grid), for the renderer's setBlendMask.
// `camera` is the camera image size the mappings were fitted in.
std::vector<cv::Mat> makeBlendMasks(const std::vector<SurfaceMapping>& mappings, const std::vector<cv::Size>& projectors,
                                    cv::Size camera, double gamma = 2.2);

}  // namespace keystone::vision::surface
