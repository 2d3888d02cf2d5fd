// The coordinate chain of the GL homography warp, kept apart from GL so it
// can be checked on its own.
//
// The warp is drawn as one full-screen quad. Each vertex carries its NDC
// position n = (nx, ny, 1); the vertex shader multiplies it by one 3x3 matrix
//   M = S * H_in_out * P
// and hands the result to the fragment shader as a *homogeneous* 3-vector.
// M n is linear in n, and the rasteriser interpolates varyings linearly in
// screen space (w = 1 for a flat quad), so at every fragment the varying is
// exactly M n_fragment; dividing by its z there gives the exact projective
// texture coordinate. (Splitting the quad into two triangles with 2-D
// texture coordinates would interpolate affinely and bend the image along
// the diagonal.)
//
// P: NDC -> output pixel. NDC x = -1 is the left edge of pixel 0, which is
//    x = -0.5 with pixel centres at integers, and x = +1 the right edge of
//    pixel W-1, x = W - 0.5: so px = (nx + 1) W / 2 - 0.5. Rows likewise;
//    with flipY (a window surface, whose first GL row is the bottom of the
//    screen) py = (1 - ny) H / 2 - 0.5, and without (an FBO read back with
//    glReadPixels, whose first row in memory is GL row 0) py = (ny + 1) H / 2
//    - 0.5, so memory row y is image row y either way.
// H_in_out = H_out_in^-1: output pixel -> content pixel.
// S: content pixel -> texture coordinate. The content texture holds the
//    image with a one-texel black border (so CLAMP_TO_EDGE samples black
//    outside it, which is BORDER_CONSTANT, on GLES2 that has no
//    CLAMP_TO_BORDER). Content pixel u is texel u + border, whose centre is at
//    s = (u + border + 0.5) / (W + 2 border): OpenCV's pixel-centre
//    convention maps onto GL's texel centres, and GL_LINEAR then blends the
//    same four neighbours with the same weights as INTER_LINEAR.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <opencv2/core/types.hpp>

namespace keystone::gl {

inline Eigen::Matrix3d ndcToOutputPixel(cv::Size out, bool flipY) {
    const double sy = flipY ? -1.0 : 1.0;
    Eigen::Matrix3d P;
    P << out.width / 2.0, 0, out.width / 2.0 - 0.5,
         0, sy * out.height / 2.0, out.height / 2.0 - 0.5,
         0, 0, 1;
    return P;
}

inline Eigen::Matrix3d contentPixelToTexcoord(cv::Size in, int border) {
    const double w = in.width + 2.0 * border, h = in.height + 2.0 * border;
    Eigen::Matrix3d S;
    S << 1.0 / w, 0, (border + 0.5) / w,
         0, 1.0 / h, (border + 0.5) / h,
         0, 0, 1;
    return S;
}

// M above, scaled to unit max-norm (it is homogeneous) so single-precision
// shaders see well-conditioned numbers.
inline Eigen::Matrix3d ndcToContentTexcoord(const Eigen::Matrix3d& H_out_in, cv::Size in, cv::Size out,
                                            bool flipY, int border) {
    const Eigen::Matrix3d M = contentPixelToTexcoord(in, border) * H_out_in.inverse() * ndcToOutputPixel(out, flipY);
    return M / M.cwiseAbs().maxCoeff();
}

}  // namespace keystone::gl
