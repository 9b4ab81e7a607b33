#include "host/ocl/event.hpp"

#include "host/ocl/cl_error.hpp"

namespace ctrlavatar::ocl {

Event::Event(const Event& o) : event_(o.event_) {
  if (event_) clRetainEvent(event_);
}

Event& Event::operator=(const Event& o) {
  if (this != &o) {
    if (o.event_) clRetainEvent(o.event_);
    if (event_) clReleaseEvent(event_);
    event_ = o.event_;
  }
  return *this;
}

Event& Event::operator=(Event&& o) noexcept {
  if (this != &o) {
    if (event_) clReleaseEvent(event_);
    event_ = o.event_;
    o.event_ = nullptr;
  }
  return *this;
}

Event::~Event() {
  if (event_) clReleaseEvent(event_);
}

void Event::wait() const {
  if (!event_) return;  // an empty event stands for work that needed no command (e.g. a zero-size launch)
  check(clWaitForEvents(1, &event_), "clWaitForEvents");
}

double Event::elapsed_ns() const {
  if (!event_) return 0.0;
  wait();
  cl_ulong start = 0, end = 0;
  check(clGetEventProfilingInfo(event_, CL_PROFILING_COMMAND_START, sizeof(start), &start, nullptr),
        "clGetEventProfilingInfo", "CL_PROFILING_COMMAND_START");
  check(clGetEventProfilingInfo(event_, CL_PROFILING_COMMAND_END, sizeof(end), &end, nullptr),
        "clGetEventProfilingInfo", "CL_PROFILING_COMMAND_END");
  return static_cast<double>(end - start);
}

std::vector<cl_event> raw_events(const std::vector<Event>& events) {
  std::vector<cl_event> raw;
  for (const auto& e : events)
    if (e.valid()) raw.push_back(e.get());
  return raw;
}

}  // namespace ctrlavatar::ocl
