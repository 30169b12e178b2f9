// The r4d command's argument parser, for fuzz_tool_args (the tool without its main): the
// vector and every number it carries.
#define R4D_TOOL_NO_MAIN
#include "../apps/r4d/r4d.cpp"

void parse_r4d_args(int argc, char** argv) {
    const Args a = parse(argc, argv);
    (void)a.number("--cutoff", 40, 1, 1000);
    (void)a.number("--epochs", 1, 1, 100000);
    (void)a.number("--sigma", 0, 0, 10000);
    (void)a.number("--seed", 1, 0, 1e9);
    if (a.command == "train" && a.find("--model")) (void)models::find_model(*a.find("--model"));
}
