#pragma once
// `ctrlavatar report DIR`: DIR/report.md and DIR/report.html from whatever a demo folder holds
// (docs/formats.md, "Demo folders"): the subject, the avatars with and without the IDN, the
// evaluation table with the acceptance checks, the texture, the animation, the export with an
// interactive viewer (three.js from Debian's libjs-three, copied beside the report; the glb
// embedded as base64 because browsers refuse to fetch file:// URLs), timings and the device.
//
// Every part is either shown (its pictures by relative path, its tables) or named on a line
// "not built: <what> (<the stage that makes it>)": never a placeholder picture. Both files come
// from one list of blocks (heading, text, table, image, gallery, not-built, viewer), so the
// Markdown and the HTML always say the same. A file that is present but unreadable is a visible
// "unreadable: FILE: problem" line and a problem in the summary; the report is still written.
//
// The viewer page (report.html) takes URL parameters for tests and stills:
//   ?t=SECONDS   pose the first animation at this time (default: play from 0)
//   &freeze=1    render that one frame and stop (no antialiasing, pixel ratio 1)
//   &viewer=only the viewer alone, filling the window (the rest of the page hidden)
//   &size=WxH    the canvas exactly W×H CSS pixels (headless browsers size the window late)
// Once the frame is drawn it logs one console line
//   CTRLAVATAR_VIEWER_CAMERA {"width", "height", "projection": [16], "view": [16], "time", ...}
// (three.js's column-major projection and world-to-camera matrices), then CTRLAVATAR_VIEWER_READY;
// any failure (and any console.error) is logged as CTRLAVATAR_VIEWER_ERROR <what> and shown on the
// page; a console.warn as CTRLAVATAR_VIEWER_WARNING <what>.
#include <filesystem>
#include <string>
#include <vector>

namespace ctrlavatar {

struct ReportRequest {
  std::filesystem::path dir;  // the demo folder; the report goes in it
  std::filesystem::path three_dir =
      "/usr/share/javascript/three";  // three.min.js, examples/js/loaders/GLTFLoader.js
};

// An acceptance threshold checked against a value the folder holds.
struct ReportCheck {
  std::string name;  // "test-frame mean CD (mm)"
  double value = 0;
  std::string relation;  // "<=", "<", "==" or ">="
  double threshold = 0;
  bool pass = false;
};

struct ReportSummary {
  std::filesystem::path markdown, html;
  std::vector<std::string> shown;      // parts found: "subject/contact_sheet.png", ...
  std::vector<std::string> not_built;  // "texture renders (ctrlavatar train-texture)", ...
  std::vector<std::string> problems;   // present but unreadable: "eval/metrics.json: ..."
  std::vector<ReportCheck> checks;     // only those whose value is present
  bool viewer = false;                 // report.html has the interactive viewer
};

// Throws std::invalid_argument when DIR is not a folder, std::runtime_error when the report cannot
// be written. Everything written (report.md, report.html, report_assets/) goes through a temporary
// name and a rename.
ReportSummary write_report(const ReportRequest& request);

}  // namespace ctrlavatar
