"""The gracefully-prepares graph of a library, explicit or factored through junctions."""
