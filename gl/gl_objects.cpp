#include "gl/gl_objects.hpp"

#include <cstdio>
#include <stdexcept>
#include <vector>

namespace keystone::gl {

Texture makeTexture() {
    GLuint n = 0;
    glGenTextures(1, &n);
    return Texture(n);
}

Buffer makeBuffer() {
    GLuint n = 0;
    glGenBuffers(1, &n);
    return Buffer(n);
}

Framebuffer makeFramebuffer() {
    GLuint n = 0;
    glGenFramebuffers(1, &n);
    return Framebuffer(n);
}

void checkGl(const char* what) {
    const GLenum e = glGetError();
    if (e == GL_NO_ERROR) return;
    char buf[32];
    std::snprintf(buf, sizeof buf, "GL error 0x%04x", e);
    throw std::runtime_error(std::string(what) + ": " + buf);
}

namespace {

Shader compile(GLenum type, const std::string& defines, const char* source) {
    // ESSL 1.00: the #version line must come first, the defines after it.
    const std::string text = "#version 100\n" + defines + source;
    Shader s(glCreateShader(type));
    const char* ptr = text.c_str();
    glShaderSource(s.get(), 1, &ptr, nullptr);
    glCompileShader(s.get());
    GLint ok = GL_FALSE;
    glGetShaderiv(s.get(), GL_COMPILE_STATUS, &ok);
    if (!ok) {
        GLint len = 0;
        glGetShaderiv(s.get(), GL_INFO_LOG_LENGTH, &len);
        std::vector<char> log(static_cast<std::size_t>(len > 1 ? len : 1), '\0');
        glGetShaderInfoLog(s.get(), len, nullptr, log.data());
        throw std::runtime_error(std::string("Failed to compile the ") +
                                 (type == GL_VERTEX_SHADER ? "vertex" : "fragment") + " shader: " + log.data());
    }
    return s;
}

}  // namespace

Program buildProgram(const std::string& defines, const char* vertexSource, const char* fragmentSource) {
    Shader vs = compile(GL_VERTEX_SHADER, defines, vertexSource);
    Shader fs = compile(GL_FRAGMENT_SHADER, defines, fragmentSource);
    Program p(glCreateProgram());
    glAttachShader(p.get(), vs.get());
    glAttachShader(p.get(), fs.get());
    glBindAttribLocation(p.get(), 0, "a_ndc");
    glLinkProgram(p.get());
    GLint ok = GL_FALSE;
    glGetProgramiv(p.get(), GL_LINK_STATUS, &ok);
    if (!ok) {
        GLint len = 0;
        glGetProgramiv(p.get(), GL_INFO_LOG_LENGTH, &len);
        std::vector<char> log(static_cast<std::size_t>(len > 1 ? len : 1), '\0');
        glGetProgramInfoLog(p.get(), len, nullptr, log.data());
        throw std::runtime_error(std::string("Failed to link the shader program: ") + log.data());
    }
    return p;
}

}  // namespace keystone::gl
