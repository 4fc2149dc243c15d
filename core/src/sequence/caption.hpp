#pragma once
// A line of text in a 5x7 pixel font, for the captions of the pictures reglab
// draws itself (model_top.png says which axis is up). Upper case letters,
// digits and ( ) , . - + : = ' and space; lower case is drawn as upper case,
// anything else as a space.
#include <cstdint>
#include <string>
#include <vector>

namespace reglab {

// Adds a white band above the RGB image (w x h, row-major) holding `text` in
// black, at 2x when it fits in w, else 1x (then cut to what fits). Returns the new height.
int add_caption(std::vector<std::uint8_t>& rgb, int w, int h, const std::string& text);

}  // namespace reglab
