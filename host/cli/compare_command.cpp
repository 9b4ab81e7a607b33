// `ctrlavatar compare A B [--samples N] [--labels-a L.npy] [--out m.json]`: CD, CD-MAX (mm), NC and IoU
// between two meshes (host/stages/compare.hpp), as a short table and optionally JSON.
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/compare.hpp"

namespace ctrlavatar::cli {

Run add_compare(CLI::App& cmd) {
  auto request = std::make_shared<CompareRequest>();
  auto distances = std::make_shared<std::string>("auto");
  auto& r = *request;
  cmd.add_option("A", r.a, "the first mesh (e.g. a reconstruction), .ply or .obj")->required();
  cmd.add_option("B", r.b, "the second mesh (e.g. the ground truth), .ply or .obj")->required();
  cmd.add_option("--samples", r.options.samples, "surface samples per mesh (default 10000)")
      ->check(CLI::Range(1, 100000000));
  cmd.add_option("--seed", r.options.seed, "seed of the surface samples (default 1)");
  cmd.add_option("--volume-samples", r.options.volume_samples,
                 "grid points in the union of the boxes for the volume IoU (default 200000; 0: skip)");
  cmd.add_option("--distances", *distances, "where to compute distances: auto, host, device (default auto)")
      ->check(CLI::IsMember({"auto", "host", "device"}));
  cmd.add_option("--labels-a", r.labels_a,
                 "per-vertex body parts of A (.npy: 0 body, 1 face, 2/3 hands) for the hands and face rows");
  cmd.add_option("--labels-b", r.labels_b, "per-vertex body parts of B (.npy), as --labels-a");
  cmd.add_option("--out", r.out, "write the metrics as JSON here");
  return [request, distances](const GlobalOptions& g) {
    request->options.distances = *distances == "host"     ? geometry::DistanceBackend::Host
                                 : *distances == "device" ? geometry::DistanceBackend::Device
                                                          : geometry::DistanceBackend::Automatic;
    const auto ctx = g.context();
    const auto report = compare_mesh_files(*request, ctx.get());
    std::cout << report.table;
    if (!request->out.empty()) std::cout << "wrote " << request->out.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
