"""ARM-side driver of the GNG accelerator: what runs on the Zynq's ARM and nothing else (register map,
fixed-point conversions, one method per command over an MMIO object, the GNG training loop; the update
engine's register map and DMA buffer formats). Depends on
`discmahn_models` for the shared spec only; never on `discmahn` or the simulation harness."""
