// `ctrlavatar extract NETWORK [--resolution 256] [--out mesh.ply]`: the surface of an occupancy
// network as a binary PLY (host/stages/extract.hpp; NETWORK is an avatar folder or the small JSON
// described there).
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/extract.hpp"

namespace ctrlavatar::cli {

Run add_extract(CLI::App& cmd) {
  auto request = std::make_shared<geometry::ExtractRequest>();
  auto& r = *request;
  r.out = "mesh.ply";
  cmd.add_option("NETWORK", r.network,
                 "an avatar folder (train-geometry's --out: its occupancy field, box and margin; the "
                 "canonical mesh checks are printed) or a lone network: a JSON file {config, checkpoint, "
                 "box, level?, inside?, margin?} (see host/stages/extract.hpp)")
      ->required();
  cmd.add_option("--resolution", r.resolution,
                 "final grid cells a side: base · 2^k, at most 512 (default 256)");
  cmd.add_option("--base-resolution", r.base_resolution,
                 "the first level's cells a side (default 32; equal to --resolution: dense evaluation)");
  cmd.add_option("--out", r.out, "the PLY to write (default mesh.ply)");
  cmd.add_flag("--all-components", r.all_components, "keep every connected component (default: the largest)");
  cmd.add_option("--decimate", r.decimate_to,
                 "quadric-decimate the mesh to this many vertices (default: as marched)")
      ->check(CLI::Range(size_t(100), size_t(100000000)));
  return [request](const GlobalOptions& g) {
    auto ctx = g.context();
    const auto report = geometry::extract_mesh(*ctx, *request, std::cout);
    std::cout << report.summary << "\nwrote " << request->out.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
