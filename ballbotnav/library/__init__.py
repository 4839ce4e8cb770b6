"""The library: a verified policy palette tiled over a map at its scale ladder."""
