#include <iostream>

#include "frontends/cli.h"

int main(int argc, char** argv) { return amortile::run_cli(argc, argv, std::cout, std::cerr); }
