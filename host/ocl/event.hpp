#pragma once
// An owned cl_event: wait on it, and read its elapsed device time (queues profile by default).
#include <CL/cl.h>

#include <vector>

namespace ctrlavatar::ocl {

class Event {
 public:
  Event() = default;
  explicit Event(cl_event e) : event_(e) {}  // takes ownership
  Event(const Event& o);
  Event& operator=(const Event& o);
  Event(Event&& o) noexcept : event_(o.event_) { o.event_ = nullptr; }
  Event& operator=(Event&& o) noexcept;
  ~Event();

  cl_event get() const { return event_; }
  cl_event* out() { return &event_; }  // for clEnqueue*(…, &event): the Event must be empty
  bool valid() const { return event_ != nullptr; }

  void wait() const;
  // Device time from CL_PROFILING_COMMAND_START to _END, in nanoseconds; waits first.
  double elapsed_ns() const;
  double elapsed_ms() const { return elapsed_ns() * 1e-6; }

 private:
  cl_event event_ = nullptr;
};

// The raw handles of a wait list (empty events are skipped).
std::vector<cl_event> raw_events(const std::vector<Event>& events);

}  // namespace ctrlavatar::ocl
