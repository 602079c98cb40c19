// The time written into outputs as provenance (a CRF file's header, an EXR's capture date): now, or the
// SOURCE_DATE_EPOCH environment variable (seconds since 1970, the reproducible-builds.org convention) when it
// is set, so that runs with the same inputs can give byte-identical files (docs/hardening.md, "Determinism").
#pragma once

#include <ctime>
#include <string>

namespace hdrslam {

// SOURCE_DATE_EPOCH if it holds a non-negative whole number, else the current time.
std::time_t ProvenanceTime();
// ProvenanceTime() in UTC, formatted by strftime's `format` (e.g. "%Y-%m-%dT%H:%M:%SZ").
std::string FormatProvenanceTime(const char* format);

}  // namespace hdrslam
