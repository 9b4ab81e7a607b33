#pragma once
// A typed device buffer: a count of T, a label for error messages, and size-checked transfers.
// Device memory is never assumed to be zero (PoCL does not clear it): fill what you read.
#include <CL/cl.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "host/ocl/cl_error.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/event.hpp"

namespace ctrlavatar::ocl {

template <class T>
class Buffer {
  static_assert(std::is_trivially_copyable_v<T>, "device buffers hold trivially copyable elements");

 public:
  Buffer() = default;
  Buffer(Context& ctx, size_t count, std::string label, cl_mem_flags flags = CL_MEM_READ_WRITE)
      : count_(count), label_(std::move(label)) {
    if (count_ == 0) return;  // OpenCL has no empty buffers; an empty Buffer holds no cl_mem
    cl_int err = CL_SUCCESS;
    mem_ = clCreateBuffer(ctx.get(), flags, bytes(), nullptr, &err);
    check(err, "clCreateBuffer", describe());
  }
  // A buffer initialised from host data.
  Buffer(Context& ctx, const std::vector<T>& data, std::string label, cl_mem_flags flags = CL_MEM_READ_WRITE)
      : Buffer(ctx, data.size(), std::move(label), flags) {
    upload(ctx.queue(), data);
  }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept : mem_(o.mem_), count_(o.count_), label_(std::move(o.label_)) {
    o.mem_ = nullptr;
    o.count_ = 0;
  }
  Buffer& operator=(Buffer&& o) noexcept {
    if (this != &o) {
      release();
      mem_ = o.mem_;
      count_ = o.count_;
      label_ = std::move(o.label_);
      o.mem_ = nullptr;
      o.count_ = 0;
    }
    return *this;
  }
  ~Buffer() { release(); }

  cl_mem get() const { return mem_; }
  size_t size() const { return count_; }
  size_t bytes() const { return count_ * sizeof(T); }
  bool empty() const { return count_ == 0; }
  const std::string& label() const { return label_; }

  // Blocking write of `count` elements at element `offset`.
  void upload(Queue& q, const T* data, size_t count, size_t offset = 0) {
    check_range("upload", offset, count);
    if (count == 0) return;
    check(clEnqueueWriteBuffer(q.get(), mem_, CL_TRUE, offset * sizeof(T), count * sizeof(T), data, 0,
                               nullptr, nullptr),
          "clEnqueueWriteBuffer", describe());
  }
  // Blocking write of the whole buffer; the vector's size must equal size().
  void upload(Queue& q, const std::vector<T>& data) {
    if (data.size() != count_)
      throw Error("upload to " + describe() + ": host data has " + std::to_string(data.size()) + " elements");
    upload(q, data.data(), data.size(), 0);
  }

  // Blocking read of `count` elements at element `offset`.
  void download(Queue& q, T* out, size_t count, size_t offset = 0) const {
    check_range("download", offset, count);
    if (count == 0) return;
    check(clEnqueueReadBuffer(q.get(), mem_, CL_TRUE, offset * sizeof(T), count * sizeof(T), out, 0, nullptr,
                              nullptr),
          "clEnqueueReadBuffer", describe());
  }
  std::vector<T> download(Queue& q) const {
    std::vector<T> out(count_);
    download(q, out.data(), count_, 0);
    return out;
  }

  // Fills `count` elements from `offset` with `value` (queued, not blocking).
  Event fill(Queue& q, const T& value, size_t offset = 0, size_t count = npos) {
    if (count == npos) count = offset <= count_ ? count_ - offset : 0;
    check_range("fill", offset, count);
    Event e;
    if (count == 0) return e;
    if constexpr ((sizeof(T) & (sizeof(T) - 1)) == 0 && sizeof(T) <= 128) {
      check(clEnqueueFillBuffer(q.get(), mem_, &value, sizeof(T), offset * sizeof(T), count * sizeof(T), 0,
                                nullptr, e.out()),
            "clEnqueueFillBuffer", describe());
    } else {  // OpenCL fill patterns are powers of two bytes: other element sizes go through the host
      std::vector<T> host(count, value);
      upload(q, host.data(), count, offset);
    }
    return e;
  }
  // Fills with a value no computation produces, so a test sees any element a kernel forgot:
  // NaN for floating point, 0xA5 bytes otherwise.
  Event poison(Queue& q) {
    if constexpr (std::is_floating_point_v<T>) {
      return fill(q, std::numeric_limits<T>::quiet_NaN());
    } else {
      T v;
      std::memset(&v, 0xA5, sizeof(T));
      return fill(q, v);
    }
  }

  // Copies `count` elements of `src` (from src_offset) to this buffer at dst_offset (queued).
  Event copy_from(Queue& q, const Buffer<T>& src, size_t count = npos, size_t src_offset = 0,
                  size_t dst_offset = 0) {
    if (count == npos) count = src.size();
    src.check_range("copy source", src_offset, count);
    check_range("copy destination", dst_offset, count);
    Event e;
    if (count == 0) return e;
    check(clEnqueueCopyBuffer(q.get(), src.mem_, mem_, src_offset * sizeof(T), dst_offset * sizeof(T),
                              count * sizeof(T), 0, nullptr, e.out()),
          "clEnqueueCopyBuffer", src.describe() + " -> " + describe());
    return e;
  }

  static constexpr size_t npos = static_cast<size_t>(-1);

  std::string describe() const {
    return "buffer '" + label_ + "' of " + std::to_string(count_) + " elements";
  }

 private:
  void check_range(const char* what, size_t offset, size_t count) const {
    if (offset > count_ || count > count_ - offset)
      throw Error(std::string(what) + " of " + std::to_string(count) + " elements at offset " +
                  std::to_string(offset) + " is out of range for " + describe());
  }
  void release() {
    if (mem_) clReleaseMemObject(mem_);
    mem_ = nullptr;
  }

  cl_mem mem_ = nullptr;
  size_t count_ = 0;
  std::string label_;
};

}  // namespace ctrlavatar::ocl
