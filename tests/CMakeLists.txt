# Integration tests: run the real binaries on tiny data made by the test itself.
# Labels: "integration" for all of them, "smoke" for the quick end-to-end subset that the
# README's main command runs.
function(vloc_cli_test name script)
  add_test(NAME ${name} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/${script} ${CMAKE_BINARY_DIR})
  set_tests_properties(${name} PROPERTIES LABELS "integration;smoke" TIMEOUT 1200)
endfunction()

vloc_cli_test(cli.dataset_info cli/dataset_info_cli_test.sh)
vloc_cli_test(cli.synth cli/synth_cli_test.sh)
vloc_cli_test(cli.retrieval cli/retrieval_cli_test.sh)
vloc_cli_test(cli.pipeline cli/pipeline_cli_test.sh)
vloc_cli_test(cli.indoor cli/indoor_cli_test.sh)
vloc_cli_test(cli.panorama cli/panorama_cli_test.sh)
vloc_cli_test(cli.lund_door cli/lund_door_cli_test.sh)
vloc_cli_test(cli.layering cli/layering_test.sh)
vloc_cli_test(cli.reliability cli/reliability_test.sh)
vloc_cli_test(cli.slurm cli/slurm_cli_test.sh)
set_tests_properties(cli.slurm PROPERTIES SKIP_RETURN_CODE 77)

# In-process tests of every Run<Stage> on micro datasets (tests/support/micro_dataset.h).
vloc_test(vloc_stages_test SOURCES stages/stages_test.cc stages/local_reconstruct_checks.cc
  DEPS vloc_stage_extract vloc_stage_train vloc_stage_retrieve vloc_stage_rerank
       vloc_stage_local_reconstruct vloc_stage_geo_register vloc_stage_evaluate
       vloc_stage_verify vloc_stage_merge vloc_stage_export vloc_stage_convert vloc_stage_synth
       vloc_stage_triangulate)
