#include <gtest/gtest.h>

#include <cstdlib>

#include "host/ocl/cl_error.hpp"
#include "host/ocl/device.hpp"

using namespace ctrlavatar::ocl;

namespace {

class DeviceSelection : public ::testing::Test {
 protected:
  void SetUp() override {
    devices = list_devices();
    ASSERT_FALSE(devices.empty()) << "no OpenCL device: install pocl-opencl-icd";
    if (const char* env = std::getenv("CTRLAVATAR_DEVICE")) saved_env = env;
    unsetenv("CTRLAVATAR_DEVICE");
  }
  void TearDown() override {
    if (!saved_env.empty()) setenv("CTRLAVATAR_DEVICE", saved_env.c_str(), 1);
  }
  std::vector<DeviceInfo> devices;
  std::string saved_env;
};

TEST_F(DeviceSelection, ListsDevicesWithTheFactsThatMatter) {
  for (const auto& d : devices) {
    EXPECT_FALSE(d.name.empty());
    EXPECT_FALSE(d.platform_name.empty());
    EXPECT_GT(d.compute_units, 0u);
    EXPECT_GT(d.global_mem_bytes, 0u);
    EXPECT_GT(d.max_work_group_size, 0u);
    EXPECT_NE(d.opencl_c_version.find("OpenCL C"), std::string::npos);
    const auto text = describe(d);
    for (const char* field : {"compute units", "global memory", "local memory", "max work-group",
                              "vector width", "OpenCL C", "fp64", "int64 atomics"})
      EXPECT_NE(text.find(field), std::string::npos) << field;
  }
}

TEST_F(DeviceSelection, ByIndex) {
  for (const auto& d : devices) EXPECT_EQ(select_device(devices, std::to_string(d.index)).id, d.id);
}

TEST_F(DeviceSelection, ByTypeAndName) {
  const auto& first = devices.front();
  const std::string type = first.is_gpu() ? "gpu" : "cpu";
  EXPECT_TRUE(select_device(devices, type).type & first.type);
  // A substring of the name, in other case, picks a device with that name.
  std::string part = first.name.substr(0, std::min<size_t>(first.name.size(), 7));
  for (auto& c : part) c = std::toupper(static_cast<unsigned char>(c));
  const auto byname = select_device(devices, part);
  std::string lname = byname.name, lpart = part;
  for (auto& c : lname) c = std::tolower(static_cast<unsigned char>(c));
  for (auto& c : lpart) c = std::tolower(static_cast<unsigned char>(c));
  EXPECT_NE(lname.find(lpart), std::string::npos);
}

TEST_F(DeviceSelection, DefaultPrefersGpuThenPocl) {
  const auto d = select_device(devices, "");
  bool any_gpu = false;
  for (const auto& x : devices) any_gpu |= x.is_gpu();
  if (any_gpu) {
    EXPECT_TRUE(d.is_gpu());
  } else {
    EXPECT_TRUE(d.is_cpu());
  }
}

TEST_F(DeviceSelection, EnvironmentVariableChooses) {
  const auto& last = devices.back();
  setenv("CTRLAVATAR_DEVICE", std::to_string(last.index).c_str(), 1);
  EXPECT_EQ(select_device(devices, "").id, last.id);
  // An explicit spec wins over the environment.
  EXPECT_EQ(select_device(devices, "0").id, devices.front().id);
  setenv("CTRLAVATAR_DEVICE", "no-such-device-anywhere", 1);
  try {
    select_device(devices, "");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("CTRLAVATAR_DEVICE"), std::string::npos) << e.what();
  }
  unsetenv("CTRLAVATAR_DEVICE");
}

TEST_F(DeviceSelection, UnknownDeviceIsAClearErrorListingTheDevices) {
  for (const std::string spec : {"no-such-device-anywhere", "999", "accelerator"}) {
    bool has_accel = false;
    for (const auto& d : devices) has_accel |= (d.type & CL_DEVICE_TYPE_ACCELERATOR) != 0;
    if (spec == "accelerator" && has_accel) continue;
    try {
      select_device(devices, spec);
      FAIL() << "expected an error for '" << spec << "'";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(spec), std::string::npos) << m;
      EXPECT_NE(m.find("available devices"), std::string::npos) << m;
      EXPECT_NE(m.find(devices.front().name), std::string::npos) << m;
    }
  }
}

TEST_F(DeviceSelection, GpuRequestedWithoutGpuIsAnError) {
  bool any_gpu = false;
  for (const auto& x : devices) any_gpu |= x.is_gpu();
  if (any_gpu) GTEST_SKIP() << "this machine has a GPU";
  EXPECT_THROW(select_device(devices, "gpu"), Error);
}

}  // namespace
