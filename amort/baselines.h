#pragma once
// Image-space upscaling baselines (docs/METRICS.md, "Baselines to chart against"): a low-resolution
// shaded frame upscaled to the native size by nearest, bilinear or AMD FidelityFX Super Resolution 1
// (EASU + RCAS). The device pass (kernels/upscale.cl) and its CPU twin give the same bytes.
//
// Sizes: input and output 1..32768 per axis. Nearest and bilinear also downscale (the same
// formulas: point sampling, 2x2 taps, so they alias); FSR upscales only (output >= input on both
// axes, equal allowed: EASU at 1x and RCAS then act as a light sharpener), as AMD's EASU is built
// for. Anything else throws InputError.
// Alpha: nearest copies the texel's alpha, bilinear interpolates it like R, G, B, FSR interpolates
// it bilinearly at EASU's sample position and RCAS passes it through: an opaque input stays opaque.
#include <string>

#include "host/cl_runtime.h"
#include "host/image_io.h"

namespace amortile {

enum class Upscaler { Nearest, Bilinear, Fsr };

const char* upscaler_name(Upscaler);            // "nearest", "bilinear", "fsr"
Upscaler parse_upscaler(const std::string&);    // throws InputError naming the value and the choices

struct FsrOptions {
  float sharpness = 0.25f;   // RCAS, in stops: 0 = strongest, each +1 halves it (finite, >= 0)
  bool rcas = true;          // false: EASU alone
};

// The CPU twin: the same float operations as the kernels, in the same order.
RgbaImage upscale_cpu(const RgbaImage& low, int out_w, int out_h, Upscaler u, const FsrOptions& fsr = {});

// The device version; its buffers are kept and reused while the sizes stay the same.
class UpscalePass {
 public:
  explicit UpscalePass(Runtime& rt);
  RgbaImage run(const RgbaImage& low, int out_w, int out_h, Upscaler u, const FsrOptions& fsr = {});

 private:
  Runtime& rt_;
  cl::Kernel nearest_, bilinear_, easu_, rcas_;
  cl::Buffer in_, out_, mid_;
  std::size_t in_bytes_ = 0, out_bytes_ = 0, mid_bytes_ = 0;
};

}  // namespace amortile
