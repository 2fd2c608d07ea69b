vloc_library(vloc_stage_synth
  SOURCES building.cc city.cc city_plan.cc query_maps.cc special.cc synth.cc textures.cc views.cc
  DEPS vloc_render vloc_io vloc_image)
vloc_stage(synth vloc_stage_synth main.cc)
vloc_test(vloc_synth_test SOURCES synth_test.cc DEPS vloc_stage_synth)
