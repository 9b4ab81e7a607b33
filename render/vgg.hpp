#pragma once
// VGG16 features up to relu4_3 on the device, with the backward to the input image, and the
// perceptual loss of the texture stage (kernels/render_vgg.cl, math in docs/kernels.md "VGG16
// perceptual loss").
//
// The network: the 10 convolutions of torchvision's vgg16().features[0:23], each 3×3, pad 1,
// + bias + ReLU, a 2×2 max-pool (stride 2, floor) after conv1_2, conv2_2 and conv3_3:
//   conv1_1 conv1_2 | pool conv2_1 conv2_2 | pool conv3_1 conv3_2 conv3_3 | pool conv4_1 conv4_2 conv4_3
// Input: RGB in [0, 1], B × H × W × 3 interleaved (the rasterizer's layout); halved first by a 2×2
// average (= bilinear at scale ½) when a side exceeds 512 px, then normalised with ImageNet's mean
// and std. Each convolution is im2col (a kernel) + nn/'s GEMM (nn/gemm.hpp, bias fused) + ReLU;
// its input gradient is the GEMM with the weights untransposed + col2im. The im2col matrix is
// built in chunks of pixel rows so that it stays under a fixed budget (kIm2colBudgetBytes, capped
// by the device's largest allocation).
//
// The perceptual loss (the common VGGPerceptualLoss that REFERENCE.md's "VGG16 perceptual,
// features to relu4_3" names): Σ over relu1_2, relu2_2, relu3_3, relu4_3 of mean |φ(a) − φ(b)|.
//
// Weights: pretrained weights cannot be downloaded here. The file format (docs/formats.md,
// "VGG16 weights", with the recipe that writes it from torchvision's state dict):
//   8 bytes magic "CAVGG16\n", uint32 version (1), uint32 layer count (10), then per layer
//   uint32 cout, cin, kh, kw (3, 3), float32 weight[cout][cin][3][3] (torch order), float32
//   bias[cout]; all little-endian, nothing after the last layer. Layer 0 has cin = 3 and each
//   layer's cin is the previous cout; any channel counts (tests use a few), the same structure.
// Without a file the perceptual term is off: make_perceptual_loss says so in its message, which
// the caller logs once and reports.
#include <array>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/gemm.hpp"
#include "render/image_losses.hpp"

namespace ctrlavatar::render {

constexpr size_t kVggConvs = 10;
constexpr size_t kVggHalveAbove = 512;
constexpr double kImagenetMean[3] = {0.485, 0.456, 0.406};
constexpr double kImagenetStd[3] = {0.229, 0.224, 0.225};
constexpr size_t kIm2colBudgetBytes = size_t(64) << 20;
// Whether conv l (0-based) ends a block: its ReLU output is a loss feature, a pool follows.
constexpr bool vgg_block_end(size_t l) { return l == 1 || l == 3 || l == 6 || l == 9; }
// torchvision's channel counts: input 3, then the 10 convolutions' outputs.
std::vector<size_t> vgg16_channels();
// The torchvision state-dict index of conv l (features.<i>.weight).
size_t vgg16_feature_index(size_t l);

struct VggConvWeights {
  size_t cin = 0, cout = 0;
  std::vector<float> weight;  // [cout][cin][3][3]
  std::vector<float> bias;    // [cout]
};
struct VggWeights {
  std::string source;  // the file it came from, for messages
  std::vector<VggConvWeights> convs;
  std::vector<size_t> channels() const;  // 3, then each cout
};

// Reads a weight file; throws geometry::LoadError naming the file and the field (e.g.
// "vgg.bin: conv3_2 weight: file ends after 1024 of 2359296 values") on any problem.
VggWeights read_vgg_weights(const std::filesystem::path& path);
// Writes one (temporary name, then rename). Throws std::invalid_argument on an inconsistent set.
void write_vgg_weights(const std::filesystem::path& path, const VggWeights& weights);
// The layer name of conv l: "conv1_1" … "conv4_3".
std::string vgg_layer_name(size_t l);

// The layer kernels around nn/'s GEMM; public so that tests check each layer on its own.
class VggOps {
 public:
  explicit VggOps(ocl::Context& ctx, const std::string& options = {});

  // Device copies of one convolution's weights in both GEMM layouts.
  struct Conv {
    size_t cin = 0, cout = 0;
    ocl::Buffer<float> wt;    // [9·cin][cout], k = (ky·3 + kx)·cin + ci: the forward's B
    ocl::Buffer<float> w;     // [cout][9·cin]: the input gradient's B
    ocl::Buffer<float> bias;  // [cout]
  };
  Conv upload(const VggConvWeights& w);

  // y = ReLU(conv(x) + bias): x is `in` (channels = cin), y has cout channels.
  void conv_forward(const Conv& c, const ocl::Buffer<float>& x, const ImageShape& in, ocl::Buffer<float>& y);
  // dx = ∂⟨dy, y⟩/∂x given y (the forward's output); dy is overwritten (masked by the ReLU).
  void conv_backward(const Conv& c, ocl::Buffer<float>& dy, const ocl::Buffer<float>& y, const ImageShape& in,
                     ocl::Buffer<float>& dx);
  // 2×2 max-pool (floor); out is in.height/2 × in.width/2.
  void pool_forward(const ocl::Buffer<float>& x, const ImageShape& in, ocl::Buffer<float>& y);
  void pool_backward(const ocl::Buffer<float>& dy, const ocl::Buffer<float>& x, const ImageShape& in,
                     ocl::Buffer<float>& dx);
  // Halving (when a side exceeds 512 px) and ImageNet normalisation; the output shape.
  static ImageShape prepared_shape(const ImageShape& in);
  void prepare_forward(const ocl::Buffer<float>& x, const ImageShape& in, ocl::Buffer<float>& out);
  // dx = (accumulate ? dx : 0) + ∂⟨dout, out⟩/∂x.
  void prepare_backward(const ocl::Buffer<float>& dout, const ImageShape& in, ocl::Buffer<float>& dx,
                        bool accumulate);

  // Pixel rows per im2col chunk for K = 9·cin columns.
  size_t chunk_rows(size_t K) const;
  // The im2col budget in bytes (default kIm2colBudgetBytes); tests make it small so that several
  // chunks and their seams are exercised. The chunking changes col2im's summation grouping only
  // through which chunk adds a tap, so results agree to rounding, not bit for bit.
  void set_im2col_budget(size_t bytes) { budget_ = bytes; }
  // Fills the internal scratch with NaN (tests: nothing may read what was not written).
  void poison_scratch();

 private:
  ocl::Context& ctx_;
  nn::Gemm gemm_;
  ocl::Kernel prepare_, prepare_backward_, im2col_, col2im_, im2col16_, col2im16_, relu_, relu_backward_,
      pool_, pool_backward_;
  ocl::Buffer<float> mean_, inv_std_, col_;
  size_t budget_ = kIm2colBudgetBytes;
};

class VggPerceptual {
 public:
  // `options` reach the layer kernels (tests pass -DCTRLAVATAR_MUTATE_BACKWARD=1).
  VggPerceptual(ocl::Context& ctx, const VggWeights& weights, const std::string& options = {});

  // Σ_l mean |φ_l(a) − φ_l(b)|; with grad, grad = (accumulate ? grad : 0) + grad_scale·∂loss/∂a.
  // a and b are RGB batches (channels 3).
  float loss(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
             ocl::Buffer<float>* grad = nullptr, float grad_scale = 1.0f, bool accumulate = false);

  // The texture stage compares renders with fixed target photos: set_target keeps the target's
  // features, loss_to_target then runs only the render's forward (and backward), a third less
  // work than loss(). loss() replaces the kept target with its b; poison_scratch() drops it.
  void set_target(const ocl::Buffer<float>& b, const ImageShape& shape);
  bool has_target() const { return has_target_; }
  // Throws std::logic_error without a target or with a shape other than the target's.
  float loss_to_target(const ocl::Buffer<float>& a, const ImageShape& shape,
                       ocl::Buffer<float>* grad = nullptr, float grad_scale = 1.0f, bool accumulate = false);

  // The four feature maps of a batch (relu1_2, relu2_2, relu3_3, relu4_3), downloaded, and their shapes.
  std::vector<std::vector<float>> features(const ocl::Buffer<float>& image, const ImageShape& shape,
                                           std::vector<ImageShape>* shapes = nullptr);

  // Floating-point operations of the convolutions (2 per multiply-add) for one forward; the
  // backward to the input costs the same again.
  double conv_flops(const ImageShape& shape) const;
  // Device memory a call on this batch keeps (activations of render and target, gradients;
  // about 0.45 GB per 400² view with torchvision's channels). run_forward refuses a batch whose
  // need exceeds 90 % of the device's memory, with a message to pass fewer views per call.
  size_t activation_bytes(const ImageShape& shape) const;
  const std::string& source() const { return source_; }
  VggOps& ops() { return ops_; }
  // Fills every internal buffer (activations, gradients, im2col, the L1 scratch) with NaN, so a
  // test sees a kernel that reads what nobody wrote.
  void poison_scratch();

 private:
  struct Activations {
    ocl::Buffer<float> input;                // prepared image
    std::vector<ocl::Buffer<float>> y;       // each conv's ReLU output
    std::vector<ocl::Buffer<float>> pooled;  // after block ends (index = conv index)
    std::vector<ImageShape> in_shape;        // each conv's input shape
  };
  void run_forward(const ocl::Buffer<float>& image, const ImageShape& shape, Activations& act);
  static ocl::Buffer<float>& ensure(ocl::Context& ctx, ocl::Buffer<float>& b, size_t n,
                                    const std::string& label);

  ocl::Context& ctx_;
  VggOps ops_;
  ImageLosses losses_;
  std::vector<VggOps::Conv> convs_;
  std::string source_;
  Activations act_a_, act_b_;  // act_b_: the target's
  ImageShape target_shape_;
  bool has_target_ = false;
  ocl::Buffer<float> grad_[2];
};

// The perceptual term of the texture loss: the network when `weights_path` is given (read with
// read_vgg_weights; errors propagate), else null and `message` says that the term is off and why,
// for the caller to log once and put in its report.
std::unique_ptr<VggPerceptual> make_perceptual_loss(ocl::Context& ctx,
                                                    const std::filesystem::path& weights_path,
                                                    std::string& message);

}  // namespace ctrlavatar::render
