# The trainer (LibTorch). Optional: -DWAYMARK_TRAINING=ON. Debian's libtorch-dev; install
# libopenblas0-pthread too, or LibTorch silently falls back to the reference BLAS (6× slower).

add_library(waymark_training STATIC torch_network.cpp trainer.cpp stage_data.cpp train_command.cpp)
target_link_libraries(waymark_training PUBLIC waymark_motion waymark_diffusion waymark_core waymark_flags ${TORCH_LIBRARIES})
# LibTorch's headers are not warning-clean under our flags: include them as system headers.
target_include_directories(waymark_training SYSTEM PUBLIC ${TORCH_INCLUDE_DIRS})
target_compile_options(waymark_training PUBLIC -Wno-pedantic -Wno-shadow)

# The stand-alone trainer (the `waymark train` command alone; scripts/train-device.sh). The
# trainer-only configuration (cmake/trainer_only.cmake) builds it without the rest of Waymark.
if(NOT WAYMARK_TRAINER_ONLY)
  add_executable(waymark-train train_main.cpp)
  target_link_libraries(waymark-train PRIVATE waymark_training CLI11::CLI11 nlohmann_json::nlohmann_json)
  set_target_properties(waymark-train PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endif()
