// One framebuffer object and its attachments, the one place that creates and checks them:
// a colour attachment, either a texture (readable by a later pass, nearest filtering) or a
// renderbuffer, of the given internal format, and optionally a 24-bit depth renderbuffer, all of
// width x height. Needs a current GL 3.3 context. std::runtime_error naming `owner` when the size
// is not positive or the framebuffer is incomplete (everything created is deleted first).
#pragma once

#include <epoxy/gl.h>

#include <string>

namespace prt::gl {

class Framebuffer {
 public:
  enum class Colour { Texture, Renderbuffer };
  Framebuffer(const std::string& owner, int width, int height, GLenum colour_format, Colour colour,
              bool depth);
  ~Framebuffer();
  Framebuffer(const Framebuffer&) = delete;
  Framebuffer& operator=(const Framebuffer&) = delete;

  // Binds the framebuffer and sets the viewport to its size.
  void bind() const;
  int width() const { return width_; }
  int height() const { return height_; }
  GLuint id() const { return framebuffer_; }
  GLuint colour() const { return colour_; }  // the texture or the renderbuffer

 private:
  void release();
  int width_ = 0, height_ = 0;
  bool texture_ = false;
  GLuint framebuffer_ = 0, colour_ = 0, depth_ = 0;
};

}  // namespace prt::gl
