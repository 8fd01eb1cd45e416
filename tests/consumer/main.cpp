// Uses Waymark as a library: loads a scene, plans its path, generates one motion with the
// installed models and writes it as BVH. Prints one JSON line; exits non-zero on any error.
//   consumer SCENE MODELS_DIR OUT.bvh
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "motion/bvh.h"
#include "pipeline/generate.h"
#include "planning/route.h"
#include "scene/scene.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: consumer SCENE MODELS_DIR OUT.bvh\n";
    return 2;
  }
  try {
    const waymark::Scene scene = waymark::load_scene(argv[1]);
    const waymark::ScenePlan plan = waymark::plan_scene(scene);
    const waymark::ModelSet models = waymark::ModelSet::load(argv[2]);
    waymark::GenerateOptions options;
    options.samples = 1;
    options.steps = 2;
    options.seed = 5;
    const waymark::GenerateResult result = waymark::generate_motions(scene, models, options);
    const waymark::MotionClip& clip = result.samples.at(0).clip;
    std::ofstream(argv[3]) << waymark::write_bvh(clip);
    std::cout << nlohmann::json({{"objects", scene.objects.size()},
                                 {"legs", plan.legs.size()},
                                 {"path_m", plan.legs.at(0).length},
                                 {"frames", clip.frames.size()}})
                     .dump()
              << "\n";
    return 0;
  } catch (const waymark::Error& e) {
    std::cerr << "consumer: " << e.what() << "\n";
    return 3;
  }
}
