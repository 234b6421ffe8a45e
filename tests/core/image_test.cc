#include "toile/core/image.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "test_dir.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"

namespace toile {
namespace {

using ::testing::HasSubstr;
using toile::testing::TempDir;

template <PixelType T>
Image<T> Ramp(int w, int h, int c) {
  Image<T> image(w, h, c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k) image(x, y, k) = static_cast<T>((x * 7 + y * 13 + k * 101) % 251);
  return image;
}

TEST(Image, ABayerMosaicDebayeredKeepsEachPixelsOwnSample) {
  auto check = [](auto sample) {
    using T = decltype(sample);
    const Image<T> mosaic = Ramp<T>(37, 24, 1);  // odd width: the last column is red or green
    const Image<T> rgb = Debayer(mosaic.view());
    ASSERT_EQ(rgb.channels(), 3);
    const Image<T> back = SampledMosaic<T>(rgb.view());
    // Inside the one-pixel border, which OpenCV copies from the next row or column in.
    for (int y = 1; y + 1 < mosaic.height(); ++y)
      for (int x = 1; x + 1 < mosaic.width(); ++x)
        ASSERT_EQ(back(x, y), mosaic(x, y)) << x << "," << y;
    // The other colours are interpolated: a red pixel's blue is its diagonal neighbours' mean.
    EXPECT_EQ(int(rgb(2, 2, 2)),
              (int(mosaic(1, 1)) + mosaic(3, 1) + mosaic(1, 3) + mosaic(3, 3) + 2) / 4);
  };
  check(uint8_t{});
  check(uint16_t{});
  EXPECT_TRUE(IsBayerFormat("BayerRG12"));
  EXPECT_FALSE(IsBayerFormat("Mono16"));
}

TEST(ImageIo, JpegIsReadInRgbOrderAndNeverWritten) {
  TempDir dir;
  cv::Mat bgr(24, 32, CV_8UC3, cv::Scalar(200, 40, 10));  // blue 200, green 40, red 10
  ASSERT_TRUE(cv::imwrite((dir / "a.jpg").string(), bgr, {cv::IMWRITE_JPEG_QUALITY, 98}));
  auto image = ReadImageAs<uint8_t>(dir / "a.jpg");
  ASSERT_TRUE(image) << image.error().message();
  ASSERT_EQ(image->width(), 32);
  ASSERT_EQ(image->height(), 24);
  ASSERT_EQ(image->channels(), 3);
  EXPECT_NEAR((*image)(5, 5, 0), 10, 4);
  EXPECT_NEAR((*image)(5, 5, 2), 200, 4);
  auto written = WriteImage(dir / "b.jpeg", image->view());
  ASSERT_FALSE(written);
  EXPECT_THAT(written.error().message(), HasSubstr("lossless"));

  // Truncated before its frame header, and a frame header that claims 65535 x 65535 x 255.
  std::vector<uint8_t> bytes;
  cv::imencode(".jpg", bgr, bytes);
  auto write = [&](const std::string& name, std::vector<uint8_t> content) {
    std::ofstream(dir / name, std::ios::binary)
        .write(reinterpret_cast<const char*>(content.data()), content.size());
    return ReadImage(dir / name);
  };
  auto truncated = write("short.jpg", std::vector<uint8_t>(bytes.begin(), bytes.begin() + 6));
  ASSERT_FALSE(truncated);
  EXPECT_THAT(truncated.error().message(), HasSubstr("frame header"));
  for (size_t at = 2; at + 9 < bytes.size(); ++at) {
    if (bytes[at] == 0xff && bytes[at + 1] == 0xc0) {
      bytes[at + 5] = bytes[at + 6] = bytes[at + 7] = bytes[at + 8] = 0xff;
      bytes[at + 9] = 0xff;
      break;
    }
  }
  auto huge = write("huge.jpg", bytes);
  ASSERT_FALSE(huge);
  EXPECT_THAT(huge.error().message(), HasSubstr("huge.jpg"));
}

TEST(Image, ViewsCropAndShareStorage) {
  Image<uint16_t> image = Ramp<uint16_t>(40, 30, 3);
  ImageView<uint16_t> crop = image.view().Crop(5, 6, 10, 8);
  EXPECT_EQ(crop.width(), 10);
  EXPECT_EQ(crop.row_stride(), 40 * 3);
  EXPECT_FALSE(crop.contiguous());
  EXPECT_EQ(crop(0, 0, 2), image(5, 6, 2));
  crop(1, 1, 0) = 9999;
  EXPECT_EQ(image(6, 7, 0), 9999);
  ConstImageView<uint16_t> read_only = crop;
  EXPECT_EQ(read_only(1, 1, 0), 9999);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(image.data()) % 64, 0u);
}

TEST(Image, MatInteropIsZeroCopy) {
  Image<float> image = Ramp<float>(16, 9, 2);
  cv::Mat mat = ToMat(image);
  EXPECT_EQ(mat.type(), CV_32FC2);
  EXPECT_EQ(mat.data, reinterpret_cast<uchar*>(image.data()));
  mat.at<cv::Vec2f>(3, 4)[1] = -5.f;
  EXPECT_EQ(image(4, 3, 1), -5.f);

  cv::Mat big(20, 30, CV_8UC3, cv::Scalar(1, 2, 3));
  cv::Mat roi = big(cv::Rect(2, 3, 10, 5));
  auto view = ViewOf<uint8_t>(roi);
  ASSERT_TRUE(view);
  EXPECT_EQ(view->data(), roi.data);
  EXPECT_EQ(view->row_stride(), 90);
  EXPECT_EQ((*view)(0, 0, 2), 3);
  EXPECT_FALSE(ViewOf<uint16_t>(roi));  // wrong depth is an error, not a reinterpretation
  // A cropped view converts back to a Mat with the right stride.
  cv::Mat back = ToMat(*view);
  EXPECT_EQ(back.step[0], 90u);
}

template <PixelType T>
void ExpectEqualImages(const Image<T>& a, const Image<T>& b) {
  ASSERT_EQ(a.width(), b.width());
  ASSERT_EQ(a.height(), b.height());
  ASSERT_EQ(a.channels(), b.channels());
  EXPECT_TRUE(std::equal(a.values().begin(), a.values().end(), b.values().begin()));
}

TEST(ImageIo, PngAndTiffRoundTrip8And16Bit) {
  TempDir dir;
  for (int channels : {1, 3, 4}) {
    for (const char* ext : {".png", ".tif"}) {
      auto u8 = Ramp<uint8_t>(33, 17, channels);
      auto path8 = dir / (std::string("u8_") + std::to_string(channels) + ext);
      ASSERT_TRUE(WriteImage(path8, u8.view()));
      auto read8 = ReadImageAs<uint8_t>(path8);
      ASSERT_TRUE(read8) << read8.error().message();
      ExpectEqualImages(u8, *read8);

      Image<uint16_t> u16 = Ramp<uint16_t>(33, 17, channels);
      for (auto& v : u16.values()) v = static_cast<uint16_t>(v * 257 + 3);
      auto path16 = dir / (std::string("u16_") + std::to_string(channels) + ext);
      ASSERT_TRUE(WriteImage(path16, u16.view()));
      auto read16 = ReadImageAs<uint16_t>(path16);
      ASSERT_TRUE(read16) << read16.error().message();
      ExpectEqualImages(u16, *read16);
    }
  }
}

TEST(ImageIo, ColourOrderIsRgbInMemory) {
  TempDir dir;
  Image<uint8_t> red(2, 2, 3, 0);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) red(x, y, 0) = 255;
  ASSERT_TRUE(WriteImage(dir / "red.png", red.view()));
  cv::Mat bgr = cv::imread((dir / "red.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0)[2], 255);  // OpenCV reads it as red too
}

TEST(ImageIo, ExrRoundTripsFloatAndHalfWithNamedChannels) {
  TempDir dir;
  Image<float> image(31, 19, 3);
  for (int y = 0; y < 19; ++y)
    for (int x = 0; x < 31; ++x)
      for (int c = 0; c < 3; ++c) image(x, y, c) = 0.001f * x - 0.37f * y + c * 1.5f;
  ExrWriteOptions opts;
  opts.attributes["toile:kind"] = "geometry";
  ASSERT_TRUE(WriteExr(dir / "g.exr", image.view(), {"h", "nx", "ny"}, opts));
  auto all = ReadExr(dir / "g.exr");
  ASSERT_TRUE(all) << all.error().message();
  EXPECT_EQ(all->attributes["toile:kind"], "geometry");
  auto ordered = ReadExr(dir / "g.exr", {"h", "nx", "ny"});
  ASSERT_TRUE(ordered);
  ExpectEqualImages(image, ordered->pixels);

  opts.pixel = ExrPixel::kHalf;
  auto half_written = WriteExr(dir / "half.exr", image.view(), {"h", "nx", "ny"}, opts);
  ASSERT_TRUE(half_written) << half_written.error().message();
  auto half = ReadExr(dir / "half.exr", {"h", "nx", "ny"});
  ASSERT_TRUE(half);
  for (size_t i = 0; i < image.size(); ++i) {
    EXPECT_NEAR(half->pixels.values()[i], image.values()[i],
                1e-3 * (1 + std::abs(image.values()[i])));
  }
  auto missing = ReadExr(dir / "g.exr", {"h", "nz"});
  ASSERT_FALSE(missing);
  EXPECT_THAT(missing.error().message(), HasSubstr("no channel 'nz'"));
}

TEST(ImageIo, RgbExrComesBackInRgbOrder) {
  TempDir dir;
  Image<float> image(4, 4, 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      image(x, y, 0) = 1;
      image(x, y, 1) = 2;
      image(x, y, 2) = 3;
    }
  ASSERT_TRUE(WriteExr(dir / "rgb.exr", image.view()));
  auto read = ReadImageAs<float>(dir / "rgb.exr");
  ASSERT_TRUE(read);
  EXPECT_EQ((*read)(0, 0, 0), 1);
  EXPECT_EQ((*read)(0, 0, 2), 3);
}

TEST(ImageIo, FileThatIsNotWhatItClaimsIsRefused) {
  TempDir dir;
  ASSERT_TRUE(
      WriteFileAtomic(dir / "fake.png", std::string_view("this is a text file, not an image")));
  auto png = ReadImage(dir / "fake.png");
  ASSERT_FALSE(png);
  EXPECT_EQ(png.error().code(), ErrorCode::kCorrupt);
  EXPECT_THAT(png.error().message(), HasSubstr("is not a PNG file"));
  ASSERT_TRUE(WriteImage(dir / "real.png", Ramp<uint8_t>(4, 4, 1).view()));
  std::filesystem::copy_file(dir / "real.png", dir / "real.exr");
  auto exr = ReadImage(dir / "real.exr");
  ASSERT_FALSE(exr);
  EXPECT_THAT(exr.error().message(), HasSubstr("is not a OpenEXR file"));
  EXPECT_FALSE(ReadImage(dir / "image.bmp"));
}

TEST(ImageIo, TruncatedFilesAreRefused) {
  TempDir dir;
  Image<float> big(128, 128, 3, 0.5f);
  ExrWriteOptions opts;
  opts.compression = ExrCompression::kNone;
  ASSERT_TRUE(WriteExr(dir / "full.exr", big.view(), {}, opts));
  ASSERT_TRUE(WriteImage(dir / "full.png", Ramp<uint16_t>(128, 128, 1).view()));
  for (const char* name : {"full.exr", "full.png"}) {
    auto bytes = ReadFileBytes(dir / name);
    ASSERT_TRUE(bytes);
    bytes->resize(bytes->size() / 2);
    auto cut = dir / (std::string("cut_") + name);
    ASSERT_TRUE(WriteFileAtomic(cut, *bytes));
    auto read = ReadImage(cut);
    ASSERT_FALSE(read) << name;
    EXPECT_EQ(read.error().code(), ErrorCode::kCorrupt) << read.error().message();
    EXPECT_THAT(read.error().message(), HasSubstr(cut.string()));
  }
}

TEST(Files, MissingFileAndFullDiskHaveTheirCodes) {
  auto missing = ReadFileBytes("/nonexistent/toile/file");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code(), ErrorCode::kNotFound);
  // /dev/full answers every write with ENOSPC.
  auto full = AppendFile::Open("/dev/full");
  ASSERT_TRUE(full);
  auto status = full->Append("hello\n");
  ASSERT_FALSE(status);
  EXPECT_EQ(status.error().code(), ErrorCode::kDiskFull);
  EXPECT_THAT(status.error().message(), HasSubstr("/dev/full"));
}

TEST(Files, AtomicWriteReplacesWholeFile) {
  TempDir dir;
  ASSERT_TRUE(WriteFileAtomic(dir / "a.txt", std::string_view("first")));
  ASSERT_TRUE(WriteFileAtomic(dir / "a.txt", std::string_view("second")));
  EXPECT_EQ(*ReadFileText(dir / "a.txt"), "second");
  EXPECT_FALSE(std::filesystem::exists(dir / "a.txt.tmp"));
  auto free_bytes = FreeBytes(dir.path());
  ASSERT_TRUE(free_bytes);
  EXPECT_GT(*free_bytes, 0u);
}

}  // namespace
}  // namespace toile
