// r4d-sim's argument parser, for fuzz_tool_args (the tool without its main).
#define R4D_TOOL_NO_MAIN
#include "../apps/r4d-sim/r4d_sim.cpp"

void parse_r4d_sim_args(int argc, char** argv) { (void)parse_generate(argc, argv); }
