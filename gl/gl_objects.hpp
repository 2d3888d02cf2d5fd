// Ownership of GL object names, and shader program building. GL names are
// only meaningful with their context current: owners destroy these while the
// context is current (GlRenderer makes it current in its destructor).
#pragma once

#include <GLES2/gl2.h>

#include <string>
#include <utility>

namespace keystone::gl {

template <void (*Delete)(GLuint)>
class GlName {
public:
    GlName() = default;
    explicit GlName(GLuint name) : name_(name) {}
    GlName(GlName&& other) noexcept : name_(std::exchange(other.name_, 0)) {}
    GlName& operator=(GlName&& other) noexcept {
        if (this != &other) reset(std::exchange(other.name_, 0));
        return *this;
    }
    GlName(const GlName&) = delete;
    GlName& operator=(const GlName&) = delete;
    ~GlName() { reset(); }

    GLuint get() const { return name_; }
    explicit operator bool() const { return name_ != 0; }
    void reset(GLuint name = 0) {
        if (name_) Delete(name_);
        name_ = name;
    }

private:
    GLuint name_ = 0;
};

namespace detail {
inline void deleteTexture(GLuint n) { glDeleteTextures(1, &n); }
inline void deleteBuffer(GLuint n) { glDeleteBuffers(1, &n); }
inline void deleteFramebuffer(GLuint n) { glDeleteFramebuffers(1, &n); }
inline void deleteProgram(GLuint n) { glDeleteProgram(n); }
inline void deleteShader(GLuint n) { glDeleteShader(n); }
}  // namespace detail

using Texture = GlName<detail::deleteTexture>;
using Buffer = GlName<detail::deleteBuffer>;
using Framebuffer = GlName<detail::deleteFramebuffer>;
using Program = GlName<detail::deleteProgram>;
using Shader = GlName<detail::deleteShader>;

Texture makeTexture();
Buffer makeBuffer();
Framebuffer makeFramebuffer();

// Compiles and links a program from GLSL ES sources; `defines` (lines such as
// "#define MAP_RG 1\n") go after the #version line of both. Attribute 0 is
// bound to `a_ndc`. Throws std::runtime_error with the info log on failure.
Program buildProgram(const std::string& defines, const char* vertexSource, const char* fragmentSource);

// Throws std::runtime_error("<what>: GL error 0x....") when glGetError() is set.
void checkGl(const char* what);

}  // namespace keystone::gl
