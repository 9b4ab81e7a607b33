#include "host/ocl/queue.hpp"

#include "host/ocl/cl_error.hpp"

namespace ctrlavatar::ocl {

Queue::Queue(cl_context context, cl_device_id device) {
  cl_int err = CL_SUCCESS;
  // clCreateCommandQueue is deprecated in OpenCL 2.0 but is the one call every 1.2+ driver has.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-declarations"
  queue_ = clCreateCommandQueue(context, device, CL_QUEUE_PROFILING_ENABLE, &err);
#pragma GCC diagnostic pop
  check(err, "clCreateCommandQueue", "in-order queue with profiling");
}

Queue::~Queue() {
  if (queue_) {
    clFinish(queue_);
    clReleaseCommandQueue(queue_);
  }
}

void Queue::finish() const { check(clFinish(queue_), "clFinish"); }
void Queue::flush() const { check(clFlush(queue_), "clFlush"); }

}  // namespace ctrlavatar::ocl
