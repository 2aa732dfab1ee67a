// The C++ API in a few lines: load a models folder once, edit a cloud with a
// prompt, write the result.
//   edit_minimal MODELS_DIR IN.ply OUT.ply [PROMPT] [CATEGORY] [PART] [STEPS T_R]
#include <cstdio>
#include <string>

#include "blendedpc/blendedpc.hpp"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s MODELS_DIR IN OUT [PROMPT] [CATEGORY] [PART] [STEPS T_R]\n", argv[0]);
    return 2;
  }
  try {
    blendedpc::Session session(argv[1]);              // models are loaded on first use, then kept
    blendedpc::Cloud input = blendedpc::read_cloud(argv[2]);
    blendedpc::EditRequest req;
    req.prompt = argc > 4 ? argv[4] : "shorter legs";
    req.category = argc > 5 ? argv[5] : "chair";
    if (argc > 6) req.parts = {argv[6]};
    if (argc > 8) req.steps = req.upsample_steps = std::stoi(argv[7]), req.t_r = std::stoi(argv[8]);
    blendedpc::RunOptions run;
    run.progress = [](const blendedpc::Progress& p) {
      if (p.step == p.total) std::fprintf(stderr, "%s: %d steps\n", p.stage.c_str(), p.total);
    };
    blendedpc::EditResult r = session.edit(input, req, run);
    blendedpc::write_cloud(argv[3], r.output);
    std::printf("edited %s (%s): %lld points\n", r.category.c_str(), r.parts.front().c_str(), (long long)r.output.size());
    return 0;
  } catch (const blendedpc::InputError& e) {       // bad input or options
    std::fprintf(stderr, "edit_minimal: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {              // a runtime failure
    std::fprintf(stderr, "edit_minimal: error: %s\n", e.what());
    return 1;
  }
}
