// ctrlavatar: controllable, animatable human avatars on any OpenCL device.
#include <string>
#include <vector>

#include "host/cli/commands.hpp"

int main(int argc, char** argv) { return ctrlavatar::cli::run(std::vector<std::string>(argv, argv + argc)); }
