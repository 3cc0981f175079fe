// geomr_fuzz_seeds DATA_DIR OUT_DIR: the binary seed inputs of the fuzz harnesses, made from the
// bundled data (scripts/fuzz.sh runs it once per build folder). Images are shrunk to a few dozen
// pixels, so that every execution decodes quickly; the bytes still come from the real sensors'
// frames and the bundled panorama. Written to OUT_DIR/<harness>/.

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/environment/lookup_texture.hpp"
#include "geomr/mesh/mesh.hpp"
#include "geomr/mesh/ply.hpp"

namespace {
namespace fs = std::filesystem;

fs::path gData, gOut;

cv::Mat readBundled(const std::string& relative, int flags) {
  const fs::path path = gData / relative;
  cv::Mat m = cv::imread(path.string(), flags);
  if (m.empty()) throw geomr::InputError("bundled image '" + path.string() + "' cannot be read");
  return m;
}

/// `image` shrunk to `width` pixels across; depth and labels keep their values (nearest).
cv::Mat shrink(const cv::Mat& image, int width, bool nearest) {
  cv::Mat small;
  const int height = std::max(1, image.rows * width / image.cols);
  cv::resize(image, small, cv::Size(width, height), 0, 0,
             nearest ? cv::INTER_NEAREST : cv::INTER_AREA);
  return small;
}

void write(const std::string& harness, const std::string& name, const cv::Mat& image,
           const std::vector<int>& params = {}) {
  const fs::path dir = gOut / harness;
  fs::create_directories(dir);
  if (!cv::imwrite((dir / name).string(), image, params)) {
    throw geomr::InputError("cannot write seed '" + (dir / name).string() + "'");
  }
}

void depthSeeds() {
  const cv::Mat kitchen =
      readBundled("rgbd/7scenes-redkitchen/frame-000000.depth.png", cv::IMREAD_UNCHANGED);
  write("depth_png", "7scenes.png", shrink(kitchen, 32, true));
  write("depth_png", "tum.png",
        shrink(readBundled("rgbd/single/tum/TUM_depth.png", cv::IMREAD_UNCHANGED), 32, true));
  write("depth_png", "sun.png",
        shrink(readBundled("rgbd/single/sun/SUN_depth.png", cv::IMREAD_UNCHANGED), 24, true));
  const cv::Mat nyu = readBundled("rgbd/single/nyu/NYU_depth.pgm", cv::IMREAD_UNCHANGED);
  write("depth_pgm", "nyu.pgm", shrink(nyu, 32, true));
  write("depth_pgm", "7scenes.pgm", shrink(kitchen, 16, true));
}

void colorSeeds() {
  const cv::Mat kitchen =
      readBundled("rgbd/7scenes-redkitchen/frame-000000.color.jpg", cv::IMREAD_COLOR);
  const cv::Mat sun = readBundled("rgbd/single/sun/SUN_color.jpg", cv::IMREAD_COLOR);
  write("color_jpeg", "7scenes.jpg", shrink(kitchen, 32, false), {cv::IMWRITE_JPEG_QUALITY, 90});
  write("color_jpeg", "sun-progressive.jpg", shrink(sun, 24, false),
        {cv::IMWRITE_JPEG_PROGRESSIVE, 1});
  cv::Mat grey;
  cv::cvtColor(shrink(kitchen, 16, false), grey, cv::COLOR_BGR2GRAY);
  write("color_jpeg", "grey.jpg", grey);
  write("color_png", "tum.png",
        shrink(readBundled("rgbd/single/tum/TUM_color.png", cv::IMREAD_COLOR), 32, false));
  write("color_png", "nyu.ppm",
        shrink(readBundled("rgbd/single/nyu/NYU_color.ppm", cv::IMREAD_COLOR), 24, false));
  cv::Mat rgba;
  cv::cvtColor(shrink(sun, 16, false), rgba, cv::COLOR_BGR2BGRA);
  write("color_png", "rgba.png", rgba);
  write("color_png", "grey.png", grey);
}

void floatAndPanoramaSeeds() {
  // OpenCV writes and reads EXR only when this is set before its first EXR use.
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  const cv::Mat hdr =
      readBundled("panoramas/st_fagans_interior_512.hdr", cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
  const cv::Mat pano = shrink(hdr, 32, false);
  cv::Mat luminance;
  cv::cvtColor(pano, luminance, cv::COLOR_BGR2GRAY);
  write("float_hdr", "st_fagans.hdr", pano);
  write("float_exr", "st_fagans.exr", pano);
  write("float_exr", "half.exr", pano, {cv::IMWRITE_EXR_TYPE, cv::IMWRITE_EXR_TYPE_HALF});
  write("float_exr", "luminance.exr", luminance);
  write("panorama", "st_fagans.hdr", pano);
  write("panorama", "st_fagans.exr", shrink(hdr, 16, false));
  cv::Mat srgb8;
  pano.convertTo(srgb8, CV_8U, 255.0);
  write("panorama", "picture.png", srgb8);
  write("panorama", "picture.jpg", srgb8);
  cv::Mat mask;
  cv::threshold(luminance, mask, 0.2, 255, cv::THRESH_BINARY);
  mask.convertTo(mask, CV_8U);
  write("mask", "known.png", mask);
  write("mask", "known.jpg", mask);
}

void meshAndLutSeeds() {
  fs::create_directories(gOut / "mesh_ply");
  // What GeoMR writes: a primitive with normals and uvs, and a fused-style mesh with colours.
  geomr::writePly((gOut / "mesh_ply" / "box.ply").string(),
                  geomr::makeBox(Eigen::Vector3f(0.2f, 0.1f, 0.3f)));
  geomr::Mesh fused = geomr::makeSphere(0.1f, 6, 4);
  fused.normals.clear();
  fused.uvs.clear();
  fused.colors.assign(fused.positions.size(), {200, 120, 40});
  geomr::writePly((gOut / "mesh_ply" / "fused.ply").string(), fused);

  fs::create_directories(gOut / "lut_cache");
  geomr::SingleImageOptions options;
  options.faceSize = 8;
  geomr::LookupTexture::build(cv::Size(8, 6), options)
      .save((gOut / "lut_cache" / "lut-8x6.geomrlut").string());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: geomr_fuzz_seeds DATA_DIR OUT_DIR\n");
    return 2;
  }
  gData = argv[1];
  gOut = argv[2];
  try {
    depthSeeds();
    colorSeeds();
    floatAndPanoramaSeeds();
    meshAndLutSeeds();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "geomr_fuzz_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
