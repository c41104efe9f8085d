"""Three-view volumetric reconstruction and multi-view SfM of stockpiles and particles."""
