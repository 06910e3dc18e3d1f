#include "render/gl/framebuffer.h"

#include <stdexcept>

namespace prt::gl {

Framebuffer::Framebuffer(const std::string& owner, int width, int height, GLenum colour_format,
                         Colour colour, bool depth)
    : width_(width), height_(height), texture_(colour == Colour::Texture) {
  if (width <= 0 || height <= 0)
    throw std::runtime_error(owner + ": size " + std::to_string(width) + " x " +
                             std::to_string(height) + " is not positive");
  glGenFramebuffers(1, &framebuffer_);
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  if (texture_) {
    glGenTextures(1, &colour_);
    glBindTexture(GL_TEXTURE_2D, colour_);
    glTexImage2D(GL_TEXTURE_2D, 0, static_cast<GLint>(colour_format), width, height, 0, GL_RGBA,
                 GL_FLOAT, nullptr);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glBindTexture(GL_TEXTURE_2D, 0);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, colour_, 0);
  } else {
    glGenRenderbuffers(1, &colour_);
    glBindRenderbuffer(GL_RENDERBUFFER, colour_);
    glRenderbufferStorage(GL_RENDERBUFFER, colour_format, width, height);
    glBindRenderbuffer(GL_RENDERBUFFER, 0);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_);
  }
  if (depth) {
    glGenRenderbuffers(1, &depth_);
    glBindRenderbuffer(GL_RENDERBUFFER, depth_);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
    glBindRenderbuffer(GL_RENDERBUFFER, 0);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
  }
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  const GLenum error = glGetError();
  if (status != GL_FRAMEBUFFER_COMPLETE || error != GL_NO_ERROR) {
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    release();
    throw std::runtime_error(owner + ": framebuffer status " + std::to_string(status) +
                             ", GL error " + std::to_string(error));
  }
}

void Framebuffer::release() {
  if (depth_) glDeleteRenderbuffers(1, &depth_);
  if (texture_)
    glDeleteTextures(1, &colour_);
  else
    glDeleteRenderbuffers(1, &colour_);
  glDeleteFramebuffers(1, &framebuffer_);
  framebuffer_ = colour_ = depth_ = 0;
}

Framebuffer::~Framebuffer() { release(); }

void Framebuffer::bind() const {
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  glViewport(0, 0, width_, height_);
}

}  // namespace prt::gl
