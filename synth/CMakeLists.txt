sinew_library(sinew_synth DEPS sinew_export)
