#pragma once
// Moving AI Lab grid benchmark files (Sturtevant 2012): `.map` (octile maps; `.`, `G`, `S`
// passable; `@`, `O`, `T`, `W` blocked) and `.map.scen` (version 1, tab-separated).
// Parse errors are waymark::Error naming the file and line.
#include <filesystem>
#include <string>
#include <vector>

#include "planning/astar.h"

namespace waymark {

struct MovingAiMap {
  int width = 0, height = 0;
  std::vector<std::uint8_t> blocked;  // row y = line y of the map section
  GridView view() const { return {blocked.data(), width, height}; }
};

struct MovingAiScenario {
  int bucket = 0;
  std::string map;
  int map_width = 0, map_height = 0;
  int start_x = 0, start_y = 0, goal_x = 0, goal_y = 0;
  double optimal = 0;
};

MovingAiMap read_movingai_map(const std::filesystem::path& path);
std::vector<MovingAiScenario> read_movingai_scenarios(const std::filesystem::path& path);

}  // namespace waymark
