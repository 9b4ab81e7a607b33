#pragma once
// An in-order command queue with profiling enabled. Commands are queued back to back; call
// finish() only where the host needs the results (a clFinish per kernel costs ~50 µs on PoCL).
#include <CL/cl.h>

#include <string>

namespace ctrlavatar::ocl {

class Queue {
 public:
  Queue(cl_context context, cl_device_id device);
  Queue(const Queue&) = delete;
  Queue& operator=(const Queue&) = delete;
  ~Queue();

  cl_command_queue get() const { return queue_; }
  void finish() const;
  void flush() const;

 private:
  cl_command_queue queue_ = nullptr;
};

}  // namespace ctrlavatar::ocl
