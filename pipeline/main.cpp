#include <iostream>

#include "pipeline/commands.h"

int main(int argc, char** argv) { return waymark::run_cli(argc, argv, std::cout, std::cerr); }
