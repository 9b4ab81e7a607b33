#include "geometry/io/npz.hpp"

#include <zip.h>

#include <algorithm>

#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

struct NpzArchive::Handle {
  zip_t* zip = nullptr;
  ~Handle() {
    if (zip) zip_discard(zip);  // read-only: discard, never write back
  }
};

NpzArchive::NpzArchive(const std::filesystem::path& path)
    : path_(path.string()), zip_(std::make_unique<Handle>()) {
  int err = 0;
  zip_->zip = zip_open(path_.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &err);
  if (!zip_->zip) {
    zip_error_t ze;
    zip_error_init_with_code(&ze, err);
    const std::string why = zip_error_strerror(&ze);
    zip_error_fini(&ze);
    throw LoadError(path_, "", "cannot open as an .npz (zip) archive: " + why);
  }
  const zip_int64_t n = zip_get_num_entries(zip_->zip, 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    const char* name = zip_get_name(zip_->zip, static_cast<zip_uint64_t>(i), 0);
    if (!name) continue;
    std::string key = name;
    if (key.size() > 4 && key.compare(key.size() - 4, 4, ".npy") == 0) key.resize(key.size() - 4);
    keys_.push_back(key);
  }
}

NpzArchive::~NpzArchive() = default;

bool NpzArchive::has(const std::string& key) const {
  return std::find(keys_.begin(), keys_.end(), key) != keys_.end();
}

NpyArray NpzArchive::read(const std::string& key) const {
  if (!has(key)) {
    std::string list;
    for (const auto& k : keys_) list += (list.empty() ? "" : ", ") + k;
    throw LoadError(path_, key, "missing key (the archive holds: " + list + ")");
  }
  zip_stat_t st;
  zip_stat_init(&st);
  std::string entry = key + ".npy";
  if (zip_stat(zip_->zip, entry.c_str(), 0, &st) != 0) {
    entry = key;
    if (zip_stat(zip_->zip, entry.c_str(), 0, &st) != 0)
      throw LoadError(path_, key, std::string("cannot stat entry: ") + zip_strerror(zip_->zip));
  }
  if (!(st.valid & ZIP_STAT_SIZE)) throw LoadError(path_, key, "entry has no size");
  // The largest real entry (float64 SMPL-X shapedirs) is ~100 MB; a size past 2 GiB is a corrupt
  // or hostile header, refused before allocating.
  if (st.size > (zip_uint64_t(1) << 31))
    throw LoadError(
        path_, key,
        "entry claims " + std::to_string(st.size) + " bytes uncompressed; refusing (corrupt archive?)");
  zip_file_t* f = zip_fopen(zip_->zip, entry.c_str(), 0);
  if (!f) throw LoadError(path_, key, std::string("cannot open entry: ") + zip_strerror(zip_->zip));
  std::vector<uint8_t> bytes(static_cast<size_t>(st.size));
  zip_uint64_t got = 0;
  while (got < st.size) {
    const zip_int64_t r = zip_fread(f, bytes.data() + got, st.size - got);
    if (r < 0) {
      const std::string why = zip_error_strerror(zip_file_get_error(f));
      zip_fclose(f);
      throw LoadError(path_, key, "cannot read entry (truncated or corrupt archive?): " + why);
    }
    if (r == 0) break;
    got += static_cast<zip_uint64_t>(r);
  }
  // zip_fclose reports a CRC mismatch of the decompressed data.
  const int close_err = zip_fclose(f);
  if (got != st.size)
    throw LoadError(
        path_, key,
        "entry truncated: read " + std::to_string(got) + " of " + std::to_string(st.size) + " bytes");
  if (close_err != 0) throw LoadError(path_, key, "entry fails its CRC check (corrupt archive)");
  return parse_npy(bytes.data(), bytes.size(), path_, key);
}

}  // namespace ctrlavatar::geometry
