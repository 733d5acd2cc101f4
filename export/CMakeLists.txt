sinew_library(sinew_export DEPS sinew_review)
