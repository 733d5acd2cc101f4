# glTF export (export/gltf.cc) uses Debian's shared tinygltf (libtinygltf-dev).
find_package(TinyGLTF REQUIRED)
sinew_library(sinew_export DEPS sinew_review TinyGLTF::TinyGLTF)
