// The ONNX network of `geomr inpaint --model` (OpenCV DNN's ONNX importer, then GeoMR's shape
// check with one trial run), loaded by the Inpainter constructor (environment/inpainting.hpp).

#include "fuzz_support.hpp"
#include "geomr/environment/inpainting.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("model.onnx", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_inpainting_model",
                                     [&] { geomr::Inpainter inpainter(path); });
  return 0;
}
