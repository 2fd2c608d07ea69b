vloc_library(vloc_stage_geo_register SOURCES geo_register.cc DEPS vloc_colmap vloc_geometry vloc_io)
vloc_stage(geo-register vloc_stage_geo_register main.cc)
